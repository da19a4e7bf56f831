"""Built-in gluekit plugins, installed as ``gluekit_plugins``; one module per plugin, grouped by kind."""
