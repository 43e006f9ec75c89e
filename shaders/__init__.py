"""Package marker: lets setuptools ship shaders/ as engine._shaders (see pyproject.toml)."""
