"""Whether a tuning budget can carry the conclusions drawn from it: trials per search dimension, and the trials
the importance figure needs.

- `MIN_TRIALS_PER_DIMENSION` (10): a model-based search needs about ten evaluations per
  dimension before its model of the objective is better than a guess (the "10 d" initial
  design of Bayesian optimisation, Loeppky, Sacks and Welch 2009); Optuna's TPE itself
  samples at random for its first 10 trials whatever the dimension. Below it the best trial
  is mostly the luck of the random start, and may well do worse than the config's gains on
  references it never saw.
- `IMPORTANCE_MIN_COMPLETE` (50): PED-ANOVA compares the best 10 % of the completed trials
  with all of them, and Optuna's documentation asks for at least 5 trials in that best set.
"""

MIN_TRIALS_PER_DIMENSION = 10
IMPORTANCE_MIN_COMPLETE = 50


def budget_warning(label: str, trials: int, dimensions: int) -> str | None:
    """A warning if `trials` per study are fewer than MIN_TRIALS_PER_DIMENSION per search dimension."""
    needed = MIN_TRIALS_PER_DIMENSION * dimensions
    if trials >= needed:
        return None
    return (
        f"{label}: {trials} trials for {dimensions} search dimensions, fewer than {MIN_TRIALS_PER_DIMENSION} per "
        f"dimension ({needed}): below that the best trial is mostly the luck of the random start and may do worse "
        "than the config's gains on the held-out references"
    )


def importance_note(label: str, completed: int) -> str | None:
    """Why the importance figure is not drawn (fewer than IMPORTANCE_MIN_COMPLETE completed trials), or None."""
    if completed >= IMPORTANCE_MIN_COMPLETE:
        return None
    return (
        f"{label}: no importance figure: {completed} completed trials, fewer than the {IMPORTANCE_MIN_COMPLETE} "
        "PED-ANOVA needs (at least 5 in the best 10 % it compares with all)"
    )
