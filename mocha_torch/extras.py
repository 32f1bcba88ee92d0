"""The optional parts of mocha-torch (`pip install mocha-torch[gym]`, `[export]`): what each needs,
and a clear error where it is missing."""

from __future__ import annotations

import importlib.util

EXTRAS = {"gym": ("gymnasium",), "export": ("onnx", "onnxscript", "onnxruntime")}
"""The modules that each extra's API imports (pyproject.toml pins the packages, mo-gymnasium beside gymnasium)."""


class MissingExtraError(ImportError):
    """An optional part of mocha-torch was used without the packages it needs."""


def installed(module: str) -> bool:
    """Whether `module` can be imported here (without importing it)."""
    return importlib.util.find_spec(module) is not None


def require(extra: str, what: str) -> None:
    """Refuse `what` (a command or an API) unless every module of `extra` is installed."""
    missing = [m for m in EXTRAS[extra] if not installed(m)]
    if missing:
        raise MissingExtraError(f"{what} needs {', '.join(missing)} (not installed here); "
                                f"install the extra with pip install 'mocha-torch[{extra}]'")
