"""`--set NAME.FIELD=VALUE`: parsing overrides of the per-camera effect settings.

Values are parsed by the field's declared type: float, int, bool (true/false/on/off/1/0), str, or a
tuple of floats written ``a,b,c``. An unknown name or field is an error that lists the valid ones.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from engine.components.effects import EFFECTS, setting_names


class SettingError(ValueError):
    """A --set override that names no setting or carries a value of the wrong type."""


def parse_override(text: str) -> tuple[str, str, Any]:
    """``"lighting.ambient=0"`` -> ("lighting", "ambient", 0.0)."""
    key, sep, raw = text.partition("=")
    if not sep:
        raise SettingError(f"--set {text!r}: expected NAME.FIELD=VALUE")
    name, _, field_name = key.strip().partition(".")
    cls = EFFECTS.get(name)
    fields = {f.name: f for f in dataclasses.fields(cls)} if cls else {}
    if field_name not in fields:
        raise SettingError(f"--set {key.strip()!r}: unknown setting; valid ones: {', '.join(setting_names())}")
    return name, field_name, _parse_value(key.strip(), str(fields[field_name].type), raw.strip())


def _parse_value(key: str, type_name: str, raw: str) -> Any:
    try:
        if type_name == "bool":
            lowered = raw.lower()
            if lowered in ("1", "true", "on", "yes"):
                return True
            if lowered in ("0", "false", "off", "no"):
                return False
            raise ValueError(raw)
        if type_name == "float":
            return float(raw)
        if type_name == "int":
            return int(raw)
        if type_name.startswith("tuple"):
            return tuple(float(v) for v in raw.split(","))
        return raw
    except ValueError:
        raise SettingError(f"--set {key}={raw}: expected a value of type {type_name}") from None


def apply_override(components: dict[str, Any], name: str, field_name: str, value: Any) -> None:
    """Set ``components[name].field_name``; adds the settings component when absent."""
    if name not in components:
        components[name] = EFFECTS[name]()
    current = getattr(components[name], field_name)
    if isinstance(current, tuple) and (not isinstance(value, tuple) or len(value) != len(current)):
        raise SettingError(f"--set {name}.{field_name}: expected {len(current)} comma-separated numbers")
    setattr(components[name], field_name, value)
