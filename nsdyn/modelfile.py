"""Model files: plain Python modules that build a scene from keyword parameters.

A model file defines ``build(**parameters) -> Scene``. Every parameter of
``build`` has a default; its unit is stated in the module docstring. A model
is named by a file path (``models/wrmma.py``) or by the name of a bundled
model (``wrmma``, i.e. ``nsdyn.models.wrmma``).

>>> from nsdyn.modelfile import load_model
>>> model = load_model("bouncing_ball")
>>> scene = model.build(h0=2.0)
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import inspect
import math
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from nsdyn.checks import is_number
from nsdyn.errors import ModelError, NsdynError, ParameterError
from nsdyn.scene import Scene

__all__ = ["Model", "load_model", "parse_assignments", "bundled_models"]


@dataclasses.dataclass(frozen=True)
class Model:
    """A loaded model file.

    Attributes
    ----------
    name : str
    module : module
        The model file's module.
    defaults : dict
        Every parameter of ``build`` with its default.
    """

    name: str
    module: ModuleType
    defaults: dict[str, Any]

    def build(self, **parameters: Any) -> Scene:
        """Build the scene; unknown parameter names are an error."""
        if not parameters.keys() <= self.defaults.keys():
            unknown = sorted(set(parameters) - set(self.defaults))
            raise ParameterError(
                f"unknown parameter(s) {unknown} for model {self.name!r}; "
                f"its parameters are {sorted(self.defaults)}"
            )
        for key, value in parameters.items():
            if type(value) is float and math.isfinite(value):
                continue  # the common case (a finite float passes both checks below)
            items = value if isinstance(value, (tuple, list)) else (value,)
            if any(isinstance(v, float) and not math.isfinite(v) for v in items):
                raise ParameterError(f"parameter `{key}` of model {self.name!r} is {value!r}")
            default = self.defaults[key]
            numeric = isinstance(default, (int, float)) and not isinstance(default, bool)
            if numeric and not all(is_number(v) for v in items):
                # a number, or (for a parameter given per part) a list of numbers, as --set gives it
                raise ParameterError(
                    f"parameter `{key}` of model {self.name!r} must be a number (its default is "
                    f"{default!r}), got {value!r}"
                )
        scene = self.module.build(**parameters)
        if not isinstance(scene, Scene):
            raise ModelError(f"build() of model {self.name!r} returned {type(scene).__name__}, not a Scene")
        return scene

    @property
    def doc(self) -> str:
        """The model file's docstring."""
        return inspect.getdoc(self.module) or ""

    def convert(self, name: str, text: str) -> Any:
        """Convert the text of ``--set NAME=VALUE`` to the type of the parameter's default.

        A comma-separated list (``--set k=1.5,2``) becomes a tuple, each item
        converted to that type: the value of a parameter given per part (per
        hammer, per contact); whether the model takes a sequence there is the
        model's to check. A tuple or list default takes a list (or one item)
        of the type of its first element. A ``None`` default takes ``none``,
        a number or a list of numbers (as floats); any other text is passed
        as text, as for a string default, which is never split.

        Raises
        ------
        ParameterError
            For an unknown parameter or an item that is not of the expected type,
            naming the parameter and the text.
        """
        if name not in self.defaults:
            raise ParameterError(
                f"unknown parameter {name!r} for model {self.name!r}; "
                f"its parameters are {sorted(self.defaults)}"
            )
        default = self.defaults[name]
        if isinstance(default, str):
            return text
        if isinstance(default, (tuple, list)):
            kind = type(default[0]) if default else float
            return tuple(self._item(name, item, kind) for item in _items(name, text))
        if default is None:
            if text.strip().lower() == "none":
                return None
            try:
                return self._sequence_or_item(name, text, float)
            except ParameterError:
                return text
        if isinstance(default, (bool, int, float)):
            return self._sequence_or_item(name, text, type(default))
        return text

    def _sequence_or_item(self, name: str, text: str, kind: type) -> Any:
        if "," in text:
            return tuple(self._item(name, item, kind) for item in _items(name, text))
        return self._item(name, text, kind)

    def _item(self, name: str, text: str, kind: type) -> Any:
        """One value of type ``kind`` (bool, int, float or str) from its text."""
        text = text.strip()
        try:
            if kind is bool:
                lowered = text.lower()
                if lowered in ("1", "true", "yes", "on"):
                    return True
                if lowered in ("0", "false", "no", "off"):
                    return False
                raise ValueError(text)
            if kind is int:
                return int(text)
            if kind is float:
                value = float(text)
                if not math.isfinite(value):
                    raise ValueError(text)
                return value
        except ValueError:
            what = {bool: "true or false", int: "an integer", float: "a finite float"}.get(kind, "a string")
            raise ParameterError(
                f"parameter `{name}` of model {self.name!r} expects {what}, got {text!r}"
            ) from None
        return text


def _items(name: str, text: str) -> list[str]:
    """The comma-separated items of ``text``; an empty item is an error naming ``name``."""
    items = [item.strip() for item in text.split(",")]
    if not all(items):
        raise ParameterError(f"parameter `{name}`: empty item in the list {text!r}")
    return items


def bundled_models() -> list[str]:
    """Names of the models shipped with nsdyn."""
    import nsdyn.models as pkg

    return sorted(p.stem for p in Path(pkg.__file__).parent.glob("*.py") if not p.stem.startswith("_"))


def is_model_file(text: str) -> bool:
    """Whether ``text`` names a model file (a ``.py`` path, or a file that exists), not a
    bundled model's name: the rule :func:`load_model` reads a model by. A directory is not a
    model file: ``mkdir wrmma`` for a model's results leaves the name ``wrmma`` to the model."""
    return text.endswith(".py") or Path(text).is_file()


def source_file(model: str) -> Path | None:
    """The source file of ``model`` (a model file's path or a bundled model's name); None for a
    name that is not bundled."""
    if is_model_file(model):
        return Path(model)
    if model not in bundled_models():
        return None
    import nsdyn.models as pkg

    return Path(pkg.__file__).parent / f"{model}.py"


def load_model(model: str | Path | ModuleType | Model) -> Model:
    """Load a model by file path, bundled name, module or :class:`Model`.

    Raises
    ------
    ModelError
        If the file does not exist, does not define ``build``, or a parameter
        of ``build`` has no default.
    """
    if isinstance(model, Model):
        return model
    if isinstance(model, ModuleType):
        module, name = model, model.__name__.rsplit(".", 1)[-1]
    else:
        text = str(model)
        path = Path(text)
        if is_model_file(text):
            if path.is_dir():
                raise ModelError(f"model file {text!r} is a directory")
            if not path.is_file():
                raise ModelError(f"model file {text!r} does not exist")
            name = path.stem
            spec = importlib.util.spec_from_file_location(f"nsdyn_model_{name}", path)
            if spec is None or spec.loader is None:
                raise ModelError(f"cannot load model file {text!r}")
            module = importlib.util.module_from_spec(spec)
            try:
                spec.loader.exec_module(module)
            except SyntaxError as exc:
                where = f"{exc.msg} (line {exc.lineno})"
                raise ModelError(f"model file {text!r} does not parse: {where}") from None
            except NsdynError:
                raise
            except Exception as exc:  # the file's own code failed as it was run
                raise ModelError(
                    f"model file {text!r} failed as it was loaded: {type(exc).__name__}: {exc}"
                ) from exc
        else:
            if text not in bundled_models():
                raise ModelError(
                    f"no model named {text!r}; bundled models: {', '.join(bundled_models())} "
                    "(or give a model file's path)"
                )
            name = text
            module = importlib.import_module(f"nsdyn.models.{text}")
    build = getattr(module, "build", None)
    if not callable(build):
        raise ModelError(f"model {name!r} does not define build(**parameters)")
    defaults: dict[str, Any] = {}
    missing = []
    for p in inspect.signature(build).parameters.values():
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        if p.default is inspect.Parameter.empty:
            missing.append(p.name)
        else:
            defaults[p.name] = p.default
    if missing:
        raise ModelError(f"parameters {missing} of build() in model {name!r} have no default")
    return Model(name, module, defaults)


def parse_assignments(model: Model, items: Sequence[str] | None) -> dict[str, Any]:
    """Parse ``["NAME=VALUE", ...]`` into typed parameters of ``model``."""
    out: dict[str, Any] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ParameterError(f"--set expects NAME=VALUE, got {item!r}")
        out[name.strip()] = model.convert(name.strip(), value.strip())
    return out
