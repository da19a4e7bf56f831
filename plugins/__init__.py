"""Built-in gluekit plugins, installed as ``gluekit_plugins``.

One module per plugin, grouped by kind.
"""
