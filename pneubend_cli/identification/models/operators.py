"""Compiled hysteresis operators run over a recorded input: play operators and Preisach relays.

Both are rate-independent and take `run_starts`: at each index there (the first is 0)
every operator restarts from rest at that sample's input, as a backend restarts a run
vented and at rest.

- A play (backlash) operator of radius r keeps its output z inside [u - r, u + r]:
  z(k) = min(u(k) + r, max(u(k) - r, z(k-1)))  (Krasnosel'skii & Pokrovskii 1989;
  Krejci 1996). It starts at z = u (at rest on its own input).
- A relay of thresholds (alpha >= beta) switches on when u >= alpha and off when
  u <= beta, keeping its state in between (Mayergoyz 1991). It starts on when
  alpha <= u(start): the input is taken to have risen from below the grid to u(start).
"""

import numpy as np

from pneubend_cli.core.compiled import njit


@njit(cache=True)
def play_matrix(input_values, radii, run_starts):
    """Output of each play operator (columns) at each sample (rows)."""
    samples, count = input_values.size, radii.size
    out = np.empty((samples, count))
    states = np.empty(count)
    next_run = 0
    for k in range(samples):
        u = input_values[k]
        if next_run < run_starts.size and k == run_starts[next_run]:
            states[:] = u
            next_run += 1
        for i in range(count):
            states[i] = min(u + radii[i], max(u - radii[i], states[i]))
            out[k, i] = states[i]
    return out


@njit(cache=True)
def relay_matrix(input_values, alphas, betas, run_starts):
    """State (0 or 1) of each relay (columns) at each sample (rows)."""
    samples, count = input_values.size, alphas.size
    out = np.empty((samples, count))
    states = np.zeros(count)
    next_run = 0
    for k in range(samples):
        u = input_values[k]
        if next_run < run_starts.size and k == run_starts[next_run]:
            for i in range(count):
                states[i] = 1.0 if alphas[i] <= u else 0.0
            next_run += 1
        for i in range(count):
            if u >= alphas[i]:
                states[i] = 1.0
            elif u <= betas[i]:
                states[i] = 0.0
            out[k, i] = states[i]
    return out


@njit(cache=True)
def relay_step(states, alphas, betas, u):
    """Advance relay states (in place) to input u."""
    for i in range(states.size):
        if u >= alphas[i]:
            states[i] = 1.0
        elif u <= betas[i]:
            states[i] = 0.0
