"""Package marker: lets setuptools ship scenes/ as engine._scenes (see pyproject.toml)."""
