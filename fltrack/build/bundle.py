"""What goes into every Python FMU: the block's adapter and the fltrack modules it imports
(standard library only, checked), and the deterministic zip they are written as."""
import ast
import io
import sys
import zipfile
from pathlib import Path

from .. import blocks


class BuildError(RuntimeError):
    """A block that cannot be built; the message names the file or block at fault."""


def get_block(name):
    """The registry entry of a block (BuildError for an unknown name)."""
    try:
        return blocks.block(name)
    except blocks.UnknownBlock as exc:
        raise BuildError(str(exc)) from None


def _source_dirs():
    return {"fltrack": Path(blocks.__file__).resolve().parent,
            **{b.name: b.folder for b in blocks.BLOCKS}}


def bundle_sources(block: str, adapter: str = "fmi2") -> dict[str, bytes]:
    """{path inside the bundle package: source bytes} for the block's FMU adapter
    (<block>/fmi2.py, or fmi3.py for the FMI 3 build) and everything it imports.  Paths are
    relative to the package root, e.g. 'plant/core.py'."""
    dirs = _source_dirs()
    stdlib = set(sys.stdlib_module_names)
    todo = [(block, adapter)]
    out = {}
    while todo:
        pkg, mod = todo.pop()
        rel = f"{mod}.py" if pkg == "fltrack" else f"{pkg}/{mod}.py"
        if rel in out:
            continue
        path = dirs[pkg] / f"{mod}.py"
        if not path.is_file():
            raise BuildError(f"{block}: bundled module {path} does not exist")
        src = path.read_bytes()
        out[rel] = src
        for node in ast.walk(ast.parse(src, filename=str(path))):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    top = alias.name.split(".")[0]
                    if top not in stdlib:
                        raise BuildError(f"{path}: imports {alias.name!r}, which is not in the "
                                         "standard library; FMU code must need nothing else")
            elif isinstance(node, ast.ImportFrom):
                if node.level == 0:
                    top = (node.module or "").split(".")[0]
                    if top not in stdlib:
                        raise BuildError(f"{path}: imports from {node.module!r}, which is not in "
                                         "the standard library; FMU code must need nothing else")
                    continue
                base = pkg if node.level == 1 else "fltrack"
                if node.level > 2 or (node.level == 2 and pkg == "fltrack"):
                    raise BuildError(f"{path}: relative import beyond the fltrack package")
                parts = (node.module or "").split(".")
                if node.level == 2 and parts[0] in dirs and parts[0] != "fltrack":
                    # another block's module (``from ..controller.core import x``: a planar
                    # vehicle's controller reuses the quadrotor's stepping and gains)
                    if len(parts) > 1:
                        todo.append((parts[0], parts[1]))
                    else:
                        todo.extend((parts[0], a.name) for a in node.names)
                elif node.module:
                    todo.append((base, parts[0]))
                else:
                    todo.extend((base, a.name) for a in node.names)
    for pkg in {r.split("/")[0] for r in out if "/" in r}:
        out[f"{pkg}/__init__.py"] = (dirs[pkg] / "__init__.py").read_bytes()
    out["__init__.py"] = b'"""fltrack model code bundled into one FMU (standard library only)."""\n'
    return dict(sorted(out.items()))


_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def write_zip(path: Path, files: dict[str, bytes]) -> bytes:
    """Zip files ({archive path: bytes}) to path with fixed dates, order and modes, written
    atomically; returns the archive's bytes."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            info.create_system = 3
            zf.writestr(info, files[name])
    data = buf.getvalue()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)
    return data
