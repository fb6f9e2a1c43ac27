"""The installed package's version, as every manifest and cache key records it."""

from functools import cache


@cache
def package_version() -> str:
    """The distribution's version, or `0+unknown` in a source tree that was never installed."""
    # importlib.metadata costs a noticeable share of start-up: looked up on first use only.
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pneubend")
    except PackageNotFoundError:
        return "0+unknown"
