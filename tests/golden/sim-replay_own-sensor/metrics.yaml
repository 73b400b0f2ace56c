frames: 30
plugin_errors: 0
