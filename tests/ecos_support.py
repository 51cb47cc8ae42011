"""Ecos (ecospy) for the interoperability tests, or a skip that says why it cannot load."""

import pytest


def require_ecospy():
    """The ecospy module; skips the test when it is missing or its native library cannot load
    (without Debian's libtbb12, ``import ecospy`` raises OSError, which importorskip lets through)."""
    try:
        import ecospy
    except ImportError as exc:
        pytest.skip(f"ecospy is not installed ({exc}); pip install '.[test]'", allow_module_level=True)
    except OSError as exc:
        pytest.skip(f"ecospy cannot load its native library: {exc} (install Debian's libtbb12; .ci/run does)",
                    allow_module_level=True)
    return ecospy
