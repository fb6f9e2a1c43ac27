"""Hysteresis identification: pressure waveforms, dead-zone measurement."""
