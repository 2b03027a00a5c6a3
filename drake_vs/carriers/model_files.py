"""The files a robot's description makes Drake open, checked before Drake opens any.

Drake's parsers open what the directives name (add_model, add_directives), what those
files include (SDFormat's and MJCF's <include>, and the meshes they name), and so on.
Some of it they cannot survive: a FIFO blocks the open for ever, a model that includes
itself recurses until the process crashes, and files that each include the next twice
double the work per level. Every file is therefore looked at first: it must be a
regular file (a mesh or a texture of at most MAX_FILE_BYTES, as a model file), and the
files, followed through every reference, must form no cycle and at most MAX_LOADS loads
in all.
"""

import re
from pathlib import Path

from pydrake.multibody.parsing import PackageMap

from drake_vs.scenario.files import MAX_FILE_BYTES, MAX_YAML_DEPTH, ScenarioError, parse_yaml, read_text, regular_file

MAX_LOADS = 256  # model and directive files Drake would parse, counted with repeats
MODEL_SUFFIXES = (".sdf", ".urdf", ".xml", ".yaml", ".yml")  # files that name other files
# References in model files: SDFormat's <uri> (an include or a mesh), URDF's mesh
# filename="...", MJCF's file="..." (an include or a mesh).
_REFERENCES = re.compile(r"<uri>\s*([^<\s][^<]*?)\s*</uri>|\b(?:filename|file)\s*=\s*[\"']([^\"']+)[\"']")


def check_model_files(package_map: PackageMap, directives) -> None:
    """Raises ScenarioError naming the first file of the directives (robot.directives)
    that is not a regular file, includes itself, or makes the whole more than MAX_LOADS
    loads; a reference that cannot be resolved is left to Drake's own message."""
    loads: dict[Path, int] = {}  # file -> the loads it makes, itself included
    try:
        paths = [path for url in _directive_urls(directives) if (path := _resolve(package_map, url, None))]
        total = sum(_count(package_map, path, [], loads) for path in paths)
    except ScenarioError as e:
        raise ScenarioError(f"robot.directives: {e}") from None
    if total > MAX_LOADS:
        raise ScenarioError(
            f"robot.directives: the model files, with what they include, are more than {MAX_LOADS} loads "
            "(files that include the same file many times over)"
        )


def _directive_urls(directives) -> list[str]:
    urls = []
    for d in directives:
        if d.add_model is not None:
            urls.append(d.add_model.file)
        if d.add_directives is not None:
            urls.append(d.add_directives.file)
    return urls


def _count(package_map: PackageMap, path: Path, stack: list[Path], loads: dict) -> int:
    """The loads of path and of everything it names, counted once per reference."""
    if path in stack:
        others = len(stack) - stack.index(path) - 1
        raise ScenarioError(f"{path} includes itself" + (f" through {others} other file(s)" if others else ""))
    if path in loads:
        return loads[path]
    regular_file(path, "model file")
    if path.suffix.lower() not in MODEL_SUFFIXES:
        _check_size(path)
        loads[path] = 0  # a mesh or a texture: opened, not parsed for more
        return 0
    if len(stack) >= MAX_YAML_DEPTH:
        raise ScenarioError(f"{path} is included more than {MAX_YAML_DEPTH} levels deep")
    total = 1
    for url in _references(path):
        child = _resolve(package_map, url, path.parent)
        if child is not None:
            total += _count(package_map, child, [*stack, path], loads)
            if total > MAX_LOADS:
                break
    loads[path] = total
    return total


def _check_size(path: Path) -> None:
    """Raises ScenarioError for a mesh or texture file of more than MAX_FILE_BYTES, which
    Drake would read whole."""
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ScenarioError(f"{path}: mesh or texture file is {size:,} bytes; at most {MAX_FILE_BYTES:,} are read")


def _references(path: Path) -> list[str]:
    """The files a model or directives file names."""
    text = read_text(path, "model file")
    if path.suffix.lower() in (".yaml", ".yml"):
        parse_yaml(path, text)  # bounded before Drake's own reader sees it
        from pydrake.multibody.parsing import LoadModelDirectives

        try:
            return _directive_urls(LoadModelDirectives(str(path)).directives)
        except RuntimeError:
            return []  # Drake says what is wrong with it when it processes the directives
    return [a or b for a, b in _REFERENCES.findall(text)]


def _resolve(package_map: PackageMap, url: str, folder: Path | None) -> Path | None:
    """The file a URL names (package://, model://, file://, or a path relative to the
    naming file's folder), an SDFormat model folder's model file, or None."""
    if "://" in url:
        try:
            path = Path(package_map.ResolveUrl(url))
        except RuntimeError:
            return None
    elif folder is not None:
        path = folder / url
    else:
        path = Path(url)
    if path.is_dir():
        return _model_in_folder(path)
    return path.absolute() if path.exists() or path.is_symlink() else None


def _model_in_folder(folder: Path) -> Path | None:
    """An SDFormat model folder's model file: the <sdf> of its model.config, else model.sdf."""
    config = folder / "model.config"
    if config.is_file():
        found = re.search(r"<sdf[^>]*>\s*([^<\s]+)\s*</sdf>", read_text(config, "model file"))
        if found:
            return (folder / found.group(1)).absolute()
    model = folder / "model.sdf"
    return model.absolute() if model.exists() else None
