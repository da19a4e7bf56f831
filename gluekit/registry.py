"""The plugin registry: entry points of group ``gluekit.plugins`` plus local folders.

Entry point names are ``kind.name`` and values ``module:attribute`` naming a
``Plugin`` object, e.g. ``"filter.voxel_grid" = "gluekit_plugins.filters.voxel_grid:plugin"``.
Built-ins and third-party distributions register the same way.

Why names from metadata: discovery reads only the entry-point metadata and
never imports plugin code, so ``gluekit plugins`` and recipe validation of
plugin names stay fast and a broken third-party plugin only hurts the recipes
that use it. The module is imported on first use (``get``), and the object is
checked to be a ``Plugin`` of the declared kind and name whose ``run`` takes the
kind's arguments (``gluekit.plugin_kinds``).

What a caller needs before choosing a plugin is metadata too: a loader's file
suffixes and whether it reads folders come from a distribution's manifest (npe2's
way), a YAML file in one of its packages named by an entry point of group
``gluekit.manifest`` (``"gluekit" = "gluekit_plugins:manifest.yaml"``). Reading it
imports that package's ``__init__`` only, never a plugin module, so finding a batch's
scans or picking a scan's loader imports no loader. A loader's declaration must agree
with its manifest (checked on import); a loader no manifest describes is imported to
learn its suffixes.

Local plugin folders (``plugin_paths:`` in a recipe or cell) hold ``*.py``
modules each exposing ``plugin`` (or ``plugins``, a list); they are imported
when the folder is added, since there is no metadata to read.

Two plugins with one kind and name: a ``PluginError`` naming both sources.
"""

from __future__ import annotations

import importlib
import importlib.resources
import importlib.util
import sys
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import Any

from gluekit.errors import PluginError, RecipeError
from gluekit.plugin import KINDS, Plugin
from gluekit.plugin_kinds import signature_problem
from gluekit.yamlpos import parse_yaml

GROUP = "gluekit.plugins"
#: Entry points naming a distribution's manifest: ``"dist" = "package:file.yaml"``.
MANIFEST_GROUP = "gluekit.manifest"
#: What a manifest may say of one loader.
MANIFEST_KEYS = ("suffixes", "reads_dirs")


@dataclass(frozen=True)
class LoaderFormat:
    """A loader's formats as its manifest gives them: lower-case suffixes with the dot
    (``(".ply",)``) and whether it reads folders (a ROS 2 bag)."""

    suffixes: tuple[str, ...]
    reads_dirs: bool


@dataclass
class Entry:
    """One known plugin: where it comes from and, once imported, the object."""

    kind: str
    name: str
    source: str
    entry_point: EntryPoint | None = None
    plugin: Plugin | None = None
    manifest: LoaderFormat | None = None


class Registry:
    """Plugins by (kind, name)."""

    def __init__(self) -> None:
        self._entries: dict[tuple[str, str], Entry] = {}
        self._paths: set[Path] = set()

    def _add(self, entry: Entry) -> None:
        key = (entry.kind, entry.name)
        old = self._entries.get(key)
        if old is not None and old.source != entry.source:
            raise PluginError(
                f"two plugins named {entry.kind}.{entry.name!r}: one from {old.source}, "
                f"one from {entry.source}; uninstall or rename one of them"
            )
        self._entries[key] = entry

    def discover_entry_points(
        self, eps: list[EntryPoint] | None = None, manifests: list[EntryPoint] | None = None
    ) -> None:
        """Read the ``gluekit.plugins`` entry points and the ``gluekit.manifest`` files
        (metadata only, no plugin module imported).

        eps, manifests : entry points to read instead of the installed ones (tests);
            given ``eps`` alone, no manifest is read.
        """
        found = list(entry_points(group=GROUP)) if eps is None else eps
        for ep in found:
            kind, _, name = ep.name.partition(".")
            source = _ep_source(ep)
            if kind not in KINDS or not name:
                raise PluginError(
                    f"{source}: entry point name must be 'kind.name' with kind one of {KINDS}"
                )
            self._add(Entry(kind, name, source, entry_point=ep))
        if manifests is None:
            manifests = list(entry_points(group=MANIFEST_GROUP)) if eps is None else []
        for ep in manifests:
            self._read_manifest(ep)

    def _read_manifest(self, ep: EntryPoint) -> None:
        """Attach a manifest's loader formats to the entry points it describes."""
        source = _ep_source(ep)
        try:
            text = (importlib.resources.files(ep.module) / ep.attr).read_text(encoding="utf-8")
            data, _ = parse_yaml(text, f"manifest {ep.value}")
        except (ImportError, OSError, ValueError, RecipeError) as err:
            raise PluginError(f"{source}: cannot read the manifest: {err}") from err
        if not isinstance(data, dict):
            raise PluginError(f"{source}: the manifest must map 'kind.name' to metadata")
        for key, meta in data.items():
            kind, _, name = str(key).partition(".")
            entry = self._entries.get((kind, name))
            if entry is None or entry.entry_point is None or not _same_dist(entry, ep):
                raise PluginError(
                    f"{source}: the manifest describes {key!r}, which no `{GROUP}` entry "
                    "point of its distribution declares"
                )
            entry.manifest = _loader_format(meta, f"{source}: {key}", kind)

    def add_folder(self, folder: Path, not_under: Path | None = None) -> None:
        """Import every ``*.py`` in ``folder`` and register the plugins it declares.

        not_under : a module whose real path lies inside this folder (the scan
            folder: a symlink planted there) is refused before it is imported.
        """
        folder = Path(folder).resolve()
        if folder in self._paths:
            return
        if not folder.is_dir():
            raise PluginError(f"plugin folder {folder} does not exist")
        paths = sorted(folder.glob("*.py"))
        if not_under is not None:
            root = Path(not_under).resolve()
            inside = [p for p in paths if p.resolve().is_relative_to(root)]
            if inside:
                raise PluginError(
                    f"plugin module {inside[0]} lies inside the scan folder {root}: not imported"
                )
        for path in paths:
            self._import_module(path)
        self._paths.add(folder)  # only once it imported: workers re-add these folders

    def folders(self) -> list[Path]:
        """The local plugin folders added so far, in order of addition."""
        return list(self._paths)

    def _import_module(self, path: Path) -> None:
        mod_name = f"gluekit_local_{abs(hash(str(path)))}_{path.stem}"
        spec = importlib.util.spec_from_file_location(mod_name, path)
        if spec is None or spec.loader is None:
            raise PluginError(f"cannot import local plugin module {path}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[mod_name] = module
        try:
            spec.loader.exec_module(module)
        except SystemExit as err:  # sys.exit() at import must not end gluekit, or pass a check
            sys.modules.pop(mod_name, None)
            raise PluginError(
                f"local plugin module {path} called sys.exit({err.code!r}) at import"
            ) from err
        except Exception as err:
            sys.modules.pop(mod_name, None)
            raise PluginError(
                f"local plugin module {path} failed to import: {type(err).__name__}: {err}"
            ) from err
        declared = getattr(module, "plugins", None) or [getattr(module, "plugin", None)]
        for plugin in declared:
            if not isinstance(plugin, Plugin):
                raise PluginError(f"{path}: expected a module-level `plugin = Plugin(...)`")
            problem = signature_problem(plugin)
            if problem:
                raise PluginError(
                    f"local file {path}: plugin {plugin.kind}.{plugin.name}: {problem}"
                )
            self._add(Entry(plugin.kind, plugin.name, f"local file {path}", plugin=plugin))

    def names(self, kind: str | None = None) -> list[tuple[str, str]]:
        """Sorted (kind, name) pairs, optionally of one kind."""
        return sorted(k for k in self._entries if kind is None or k[0] == kind)

    def has(self, kind: str, name: str) -> bool:
        """Whether a plugin of this kind and name is known (no import)."""
        return (kind, name) in self._entries

    def source(self, kind: str, name: str) -> str:
        """Where the plugin comes from, for messages."""
        return self._entries[(kind, name)].source

    def get(self, kind: str, name: str) -> Plugin:
        """Import (once) and return the plugin; PluginError if it is missing or broken."""
        entry = self._entries.get((kind, name))
        if entry is None:
            known = ", ".join(n for _, n in self.names(kind)) or "none"
            raise PluginError(f"no {kind} plugin named {name!r}; known: {known}")
        if entry.plugin is None:
            if entry.entry_point is None:
                raise PluginError(f"plugin {kind}.{name} from {entry.source} has no entry point")
            try:
                obj = entry.entry_point.load()
            except SystemExit as err:  # see _import_module
                raise PluginError(
                    f"plugin {kind}.{name} from {entry.source} called sys.exit({err.code!r}) "
                    "at import"
                ) from err
            except Exception as err:
                raise PluginError(
                    f"plugin {kind}.{name} from {entry.source} failed to import: {err}. "
                    f"Is its package fully installed? Try `pip install -e .` or reinstall it."
                ) from err
            if not isinstance(obj, Plugin) or obj.kind != kind or obj.name != name:
                raise PluginError(
                    f"{entry.source} does not point to a Plugin(kind={kind!r}, name={name!r})"
                )
            problem = signature_problem(obj)
            if problem:
                raise PluginError(f"plugin {kind}.{name} from {entry.source} refused: {problem}")
            declared = LoaderFormat(obj.suffixes, obj.reads_dirs)
            if entry.manifest is not None and entry.manifest != declared:
                raise PluginError(
                    f"plugin {kind}.{name} from {entry.source} disagrees with its manifest: "
                    f"it declares {declared}, the manifest says {entry.manifest}"
                )
            entry.plugin = obj
        return entry.plugin

    def loader_formats(self) -> list[tuple[str, tuple[str, ...], bool]]:
        """(name, suffixes, reads_dirs) of every loader, sorted by name: from its manifest
        without importing it, else from the imported plugin (broken ones left out)."""
        out = []
        for kind, name in self.names("loader"):
            entry = self._entries[(kind, name)]
            if entry.plugin is None and entry.manifest is not None:
                out.append((name, entry.manifest.suffixes, entry.manifest.reads_dirs))
                continue
            try:
                plugin = self.get(kind, name)
            except PluginError:  # a broken loader must not hide the others
                continue
            out.append((name, plugin.suffixes, plugin.reads_dirs))
        return out

    def robot_models(self) -> dict[str, str]:
        """Robot model name → description, from every check plugin's ``robot_models`` extra.

        A check plugin that knows robots by name exposes ``extras["robot_models"]``, a
        callable returning ``{name: one-line description}``; a cell's ``robot.model``
        must be one of these (or the cell gives an URDF). Broken plugins are left out.
        """
        out: dict[str, str] = {}
        for kind, name in self.names("check"):
            try:
                models = self.get(kind, name).extras.get("robot_models")
                out.update({str(k): str(v) for k, v in (models() if models else {}).items()})
            except Exception:  # a broken check plugin must not hide the others' models
                continue
        return out


def _ep_source(ep: EntryPoint) -> str:
    """An entry point and its distribution, for messages."""
    dist = getattr(ep, "dist", None)
    dist_name = f"{dist.name} {dist.version}" if dist is not None else "unknown dist"
    return f"distribution {dist_name} (entry point {ep.name} = {ep.value})"


def _same_dist(entry: Entry, manifest: EntryPoint) -> bool:
    """Whether a plugin and a manifest come from one distribution (unknown: yes)."""
    a = getattr(entry.entry_point, "dist", None)
    b = getattr(manifest, "dist", None)
    return a is None or b is None or a.name == b.name


def _loader_format(meta: Any, where: str, kind: str) -> LoaderFormat:
    """One manifest entry checked: ``{suffixes: [.ply], reads_dirs: false}``."""
    if kind != "loader":
        raise PluginError(f"{where}: a manifest describes loaders only, not {kind!r} plugins")
    if not isinstance(meta, dict) or set(meta) - set(MANIFEST_KEYS):
        raise PluginError(f"{where}: expected a mapping with keys from {MANIFEST_KEYS}")
    suffixes = meta.get("suffixes", [])
    reads_dirs = meta.get("reads_dirs", False)
    ok = isinstance(suffixes, list) and all(
        isinstance(x, str) and x.startswith(".") for x in suffixes
    )
    if not ok or not isinstance(reads_dirs, bool):
        raise PluginError(
            f"{where}: suffixes must be a list like ['.ply'] and reads_dirs true or false, "
            f"got {suffixes!r} and {reads_dirs!r}"
        )
    return LoaderFormat(tuple(x.lower() for x in suffixes), reads_dirs)


_default: Registry | None = None


def get_registry() -> Registry:
    """The process-wide registry, with installed entry points discovered."""
    global _default
    if _default is None:
        reg = Registry()
        reg.discover_entry_points()
        _default = reg
    return _default


def get_plugin(kind: str, name: str) -> Plugin:
    """Shortcut: ``get_registry().get(kind, name)``."""
    return get_registry().get(kind, name)
