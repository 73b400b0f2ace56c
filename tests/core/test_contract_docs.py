"""Every hook and every config field of every registered plugin is documented."""

from __future__ import annotations

import inspect

from navaid import hookspecs
from navaid.plugin import PluginConfig
from navaid.registry import get_registry


def test_every_hook_has_a_docstring():
    hooks = [f for n, f in vars(hookspecs).items() if n.startswith("navaid_") and callable(f)]
    assert {h.__name__ for h in hooks} == {"navaid_register_plugins", "navaid_register_commands"}
    for hook in hooks:
        doc = inspect.getdoc(hook) or ""
        assert len(doc) > 40, f"hook {hook.__name__} needs a docstring"
        for param in inspect.signature(hook).parameters:
            assert param in doc, f"hook {hook.__name__} does not document {param!r}"


def _models(config: type[PluginConfig]):
    """The config model and every nested PluginConfig model it contains."""
    seen = [config]
    for field in config.model_fields.values():
        for arg in [field.annotation, *getattr(field.annotation, "__args__", ())]:
            if isinstance(arg, type) and issubclass(arg, PluginConfig) and arg not in seen:
                seen += _models(arg)
    return seen


def test_every_registered_plugin_documents_its_config_and_itself():
    registry = get_registry()
    classes = registry.classes()
    assert "recording" in {c.name for c in classes}
    for cls in classes:
        name = cls.name
        assert (cls.__doc__ or "").strip(), f"plugin {name} has no docstring"
        assert issubclass(cls.Config, PluginConfig), f"{name}.Config must subclass PluginConfig"
        for model in _models(cls.Config):
            assert model.model_config.get("extra") == "forbid", f"{name}: {model.__name__} must forbid extra keys"
            for field_name, field in model.model_fields.items():
                assert field.description and len(field.description) > 8, (
                    f"plugin {name}: config field {model.__name__}.{field_name} needs a description "
                    "(with unit and bounds)"
                )


def test_plugin_guide_documents_every_hook_and_state_field():
    from navaid.state import ALL_FIELDS
    from tests.conftest import ROOT

    guide = (ROOT / "docs" / "plugins.md").read_text()
    for hook in ("navaid_register_plugins", "navaid_register_commands"):
        assert f"`{hook}(" in guide, hook
    for name in ALL_FIELDS:
        assert f"| `{name}` |" in guide, f"docs/plugins.md does not document state field {name!r}"
