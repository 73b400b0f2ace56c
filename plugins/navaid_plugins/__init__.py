"""navaid's built-in plugins. Each module (or sub-package) is one plugin, registered through its
own entry point in the ``navaid`` group, exactly as a third-party plugin would be."""
