# gluekit's manifest for its built-in plugins: what gluekit reads of them without
# importing their code (entry point group `gluekit.manifest`, see gluekit/registry.py).
# Keys are this distribution's `gluekit.plugins` entry point names; a loader's
# `suffixes` (lower case, with the dot) and `reads_dirs` must equal its Plugin's
# (checked when it is imported: a disagreement is a PluginError).
loader.ply: {suffixes: [.ply]}
loader.bag: {suffixes: [.bag], reads_dirs: true}
loader.e57: {suffixes: [.e57]}
