"""A plugin module that cannot be imported: trajbench lists it as unavailable with the reason."""

import trajbench_demo_plugin_missing_dependency  # noqa: F401

register = None
