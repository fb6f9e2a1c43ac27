"""Small signal operations shared by the reference generators and identification."""

import numpy as np


def moving_average(values: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average, the ends padded with the end values; a ramp passes unchanged (odd width)."""
    if width < 2 or values.size < width:
        return values
    padded = np.pad(values, (width // 2, width - 1 - width // 2), mode="edge")
    return np.convolve(padded, np.ones(width) / width, mode="valid")
