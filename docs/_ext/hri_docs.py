"""Pages generated at build time, so that what is registered is what is documented.

* ``envs/<name>.rst``: one page per id of :data:`hri_envs.ENVIRONMENTS` (a new env registered
  there gets its page with no edit here): the env class's docstring, the keyword table (type and
  meaning from :class:`hri_envs.envs.settings.EnvSettings`'s docstring, the default from the env
  as ``gym.make`` builds it), its spaces, its reward terms (read from one step's ``info``) and
  its version history.
* ``api/<module>.rst``: one page per public module of the three packages. A name a package
  re-exports in ``__all__`` is documented there (``hri_envs.forecasting.JointModelForecaster``)
  and left out of its defining module's page; a reference to either spelling resolves (autodoc
  records the defining module's name as canonical).

Env docstrings may use Gymnasium's ``## Heading`` lines: they become rubrics (in the API pages)
and sections (on the env pages). A ``## Version History`` section is the env's version history.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any

from sphinx.application import Sphinx
from sphinx.util import logging

logger = logging.getLogger(__name__)

PACKAGES = ("hri_envs", "predictors", "agents")
HEADING = re.compile(r"^(\s*)## (.+?)\s*$")


def _write(path: Path, text: str) -> None:
    """Writes only a changed page, so that an incremental build rereads only what changed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def _table(header: list[str], rows: list[list[str]], widths: str = "auto") -> str:
    lines = [".. list-table::", "   :header-rows: 1", f"   :widths: {widths}", ""]
    for row in [header, *rows]:
        cells = [c.replace("\n", " ") or " " for c in row]
        lines.append(f"   * - {cells[0]}")
        lines.extend(f"     - {c}" for c in cells[1:])
    return "\n".join(lines) + "\n"


# --- the docstrings' "## Heading" lines -------------------------------------------------------


def _split_sections(doc: str) -> tuple[str, dict[str, str]]:
    """(text before the first ``## `` heading, {heading: its text})."""
    intro: list[str] = []
    sections: dict[str, list[str]] = {}
    current = intro
    for line in doc.splitlines():
        match = HEADING.match(line)
        if match:
            current = sections.setdefault(match.group(2), [])
        else:
            current.append(line)
    return "\n".join(intro).strip(), {k: "\n".join(v).strip() for k, v in sections.items()}


def _process_docstring(app, what, name, obj, options, lines: list[str]) -> None:
    """autodoc: Gymnasium-style ``## Heading`` lines as rubrics; a constant without a docstring
    of its own gets none (not its type's: numpy's ndarray docstring under every array)."""
    type_doc = inspect.getdoc(type(obj)) if what in ("data", "attribute") else None
    first = next((line.strip() for line in lines if line.strip()), None)
    if type_doc and first and first in type_doc:
        lines.clear()
    for i, line in enumerate(lines):
        match = HEADING.match(line)
        if match:
            lines[i] = f"{match.group(1)}.. rubric:: {match.group(2)}"


# --- environment pages ------------------------------------------------------------------------


def _keyword_docs(settings_class: type | None = None) -> dict[str, tuple[str, str]]:
    """name -> (type, meaning) from the Parameters sections of the settings class's docstring
    and of its bases' (EnvSettings's by default); a subclass's entry wins."""
    from hri_envs.envs.settings import EnvSettings

    out: dict[str, tuple[str, str]] = {}
    for cls in reversed((settings_class or EnvSettings).__mro__):
        if cls.__dict__.get("__doc__"):
            out.update(_parameters_section(inspect.getdoc(cls) or ""))
    return out


def _parameters_section(doc: str) -> dict[str, tuple[str, str]]:
    """name -> (type, meaning) of one docstring's numpy-style Parameters section."""
    match = re.search(r"^Parameters\n-+\n(.*?)(?:^\S[^\n]*\n-+\n|\Z)", doc, re.S | re.M)
    out: dict[str, tuple[str, str]] = {}
    if not match:
        return out
    entry = None
    for line in match.group(1).splitlines():
        if line and not line.startswith(" "):
            names, _, kind = line.partition(" : ")
            entry = [n.strip() for n in names.split(",")], kind.strip(), []
            for name in entry[0]:
                out[name] = (entry[1], "")
        elif entry is not None and line.strip():
            entry[2].append(line.strip())
            for name in entry[0]:
                out[name] = (entry[1], " ".join(entry[2]))
    return out


def _settings_of(env) -> Any:
    return getattr(env.unwrapped, "settings", None)


def _keyword_rows(env, env_id: str) -> list[list[str]]:
    from hri_envs.envs.settings import EnvSettings

    settings = _settings_of(env)
    docs = _keyword_docs(type(settings) if settings is not None else None)
    rows = []
    for f in fields(type(settings) if settings is not None else EnvSettings):
        if not f.init:
            continue
        if settings is not None:
            default = getattr(settings, f.name)
        else:
            default = f.default if f.default is not MISSING else None
        kind, meaning = docs.get(f.name, ("", ""))
        if not meaning:
            logger.warning(
                f"{env_id}: keyword {f.name!r} has no entry in the Parameters section of its settings' docstring"
            )
        rows.append([f"``{f.name}``", kind, f"``{default!r}``", meaning])
    return rows


def _space_rows(space) -> list[list[str]]:
    from gymnasium import spaces

    items = space.spaces.items() if isinstance(space, spaces.Dict) else [("", space)]
    rows = []
    for key, sub in items:
        if isinstance(sub, spaces.Box):
            bounds = f"[{float(sub.low.min()):g}, {float(sub.high.max()):g}]"
            rows.append([f"``{key}``" if key else "", "Box", f"``{sub.shape}``", str(sub.dtype), bounds])
        else:
            rows.append([f"``{key}``" if key else "", type(sub).__name__, f"``{sub.shape}``", str(sub.dtype), ""])
    return rows


def _reward_rows(env) -> list[list[str]]:
    import numpy as np

    from hri_envs.rewards import REWARD_TERMS

    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, env.action_space.dtype))
    rows = []
    for key in sorted(k for k in info if k.startswith("reward_")):
        name = key[len("reward_") :]
        weight, scale = REWARD_TERMS.get(name, ("", ""))
        rows.append([f"``{name}``", f"{weight}", f"{scale}", f'``info["{key}"]``'])
    return rows


def _env_page(env_id: str, entry_point: str) -> str:
    import gymnasium as gym

    module_name, _, class_name = entry_point.partition(":")
    module = importlib.import_module(module_name)
    cls = getattr(module, class_name)
    intro, sections = _split_sections(inspect.getdoc(cls) or "")
    history = sections.pop("Version History", "")
    spec = gym.spec(env_id)
    env = gym.make(env_id)
    try:
        keywords = _keyword_rows(env, env_id)
        observation, action = _space_rows(env.observation_space), _space_rows(env.action_space)
        rewards = _reward_rows(env)
        episode_steps = getattr(env.unwrapped, "episode_steps", None)
    finally:
        env.close()
    summary = (inspect.getdoc(module) or "").split("\n\n")[0]
    title = env_id
    out = [title, "=" * len(title), "", summary, ""]
    out += [
        f"Class :class:`{module_name}.{class_name}`. ",
        f"Native vector env: ``{spec.vector_entry_point}``." if spec.vector_entry_point else "",
        "",
        ".. code-block:: python",
        "",
        "   import gymnasium as gym",
        "   import hri_envs",
        "",
        f'   env = gym.make("{env_id}")',
        "   # N episodes in one process:",
        f'   envs = gym.make_vec("{env_id}", num_envs=8,',
        '                       vectorization_mode="vector_entry_point")',
        "",
        intro,
        "",
    ]
    for heading, text in sections.items():
        out += [heading, "-" * len(heading), "", text, ""]
    out += ["Keywords", "-" * 8, ""]
    out += [
        "Every keyword goes to ``gym.make`` (and ``gym.make_vec``); each is checked there, with an error naming it. "
        "The defaults are this env's.",
        "",
    ]
    out += [_table(["keyword", "type", "default", "meaning"], keywords, "18 18 16 48"), ""]
    out += ["Spaces", "-" * 6, "", "Observation space (with the default keywords):", ""]
    out += [_table(["key", "space", "shape", "dtype", "bounds"], observation), ""]
    out += ["Action space:", "", _table(["", "space", "shape", "dtype", "bounds"], action), ""]
    out += ["Reward terms", "-" * 12, ""]
    out += [
        "The step reward is :func:`hri_envs.rewards.tracking_reward`, in [0, 1]: the sum of "
        "``weight * exp(-scale * error)`` over these terms (errors in rad²); each weighted term is in ``info``.",
        "",
    ]
    if episode_steps is not None:
        out += [f"An episode is {episode_steps} steps of 40 ms by default (``episode_steps``).", ""]
    out += [_table(["term", "weight", "scale (rad⁻²)", "in info"], rewards), ""]
    out += ["Version history", "-" * 15, ""]
    out += [history or f"* ``{env_id.rsplit('-', 1)[-1]}``: the first version.", ""]
    return "\n".join(out)


def _env_slug(env_id: str) -> str:
    return env_id.split("/")[-1]


def generate_env_pages(app: Sphinx) -> None:
    import hri_envs

    out = Path(app.srcdir) / "envs"
    wanted = set()
    for env_id, entry_point in hri_envs.ENVIRONMENTS.items():
        path = out / f"{_env_slug(env_id)}.rst"
        wanted.add(path)
        _write(path, _env_page(env_id, entry_point))
    for stale in out.glob("*.rst"):
        if stale not in wanted:
            stale.unlink()
    # environments.md includes this: the ids in the registry's order, each with its summary line
    rows, entries = [], []
    for env_id, entry_point in hri_envs.ENVIRONMENTS.items():
        module = importlib.import_module(entry_point.partition(":")[0])
        summary = (inspect.getdoc(module) or "").split("\n\n")[0].split(":", 1)[-1].strip()
        summary = summary[:1].upper() + summary[1:]
        rows.append(f"| [`{env_id}`](envs/{_env_slug(env_id)}.rst) | {summary} |")
        entries.append(f"envs/{_env_slug(env_id)}")
    table = "| id | what |\n|---|---|\n" + "\n".join(rows)
    toctree = "```{toctree}\n:hidden:\n\n" + "\n".join(entries) + "\n```"
    _write(out / "registered.inc", table + "\n\n" + toctree + "\n")


# --- API pages --------------------------------------------------------------------------------


def public_modules() -> list[str]:
    names = []
    for package in PACKAGES:
        names.append(package)
        pkg = importlib.import_module(package)
        for info in pkgutil.walk_packages(pkg.__path__, package + "."):
            parts = info.name.split(".")
            if any(p.startswith("_") for p in parts):
                continue
            names.append(info.name)
    return sorted(names)


def _owners(modules: list[str]) -> dict[str, set[str]]:
    """module -> the names its page leaves out, so that each object is documented once.

    An object is documented by the outermost package that re-exports it (in ``__all__``) above
    its defining module, else by its defining module; every other module that lists it in
    ``__all__`` leaves it out."""
    listed: dict[int, tuple[Any, list[tuple[str, str]]]] = {}
    for name in modules:
        module = importlib.import_module(name)
        for member in getattr(module, "__all__", ()):
            # A name a package provides lazily (a module ``__getattr__``) is not on its page.
            obj = vars(module).get(member)
            if inspect.ismodule(obj) or obj is None:
                continue
            listed.setdefault(id(obj), (obj, []))[1].append((name, member))
    leave_out: dict[str, set[str]] = {m: set() for m in modules}
    for obj, places in listed.values():
        if inspect.isclass(obj) or inspect.isfunction(obj):
            home = getattr(obj, "__module__", None)
            candidates = [m for m, _ in places if m == home or (home or "").startswith(m + ".")]
            owner = min(candidates or [m for m, _ in places], key=lambda m: (m.count("."), m))
        else:  # data: autodoc documents it only in the module that assigns it
            home = owner = _data_home(obj, places[0][1], modules) or places[0][0]
        for m, member in places:
            if m != owner:
                leave_out[m].add(member)
        if home in leave_out and home != owner:
            leave_out[home].add(getattr(obj, "__name__", places[0][1]))
    return leave_out


def _data_home(obj: Any, name: str, modules: list[str]) -> str | None:
    assigned = re.compile(rf"^{re.escape(name)}\s*(:[^=\n]*)?=", re.M)
    for m in modules:
        module = importlib.import_module(m)
        if vars(module).get(name) is obj:
            try:
                if assigned.search(inspect.getsource(module)):
                    return m
            except (OSError, TypeError):
                continue
    return None


def _module_data(name: str, leave_out: set[str]) -> dict[str, bool]:
    """A module's public constants (assigned there, or listed in its ``__all__``) -> whether
    their value is too long to show. autodoc leaves out a constant whose value's type comes from
    elsewhere (an int's ``__module__`` is builtins) or that is imported; these are documented
    explicitly."""
    module = importlib.import_module(name)
    names = set(getattr(module, "__all__", ()))
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        tree = ast.Module(body=[], type_ignores=[])
    for node in tree.body:
        targets = (
            node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        )
        names.update(t.id for t in targets if isinstance(t, ast.Name))
    out: dict[str, bool] = {}
    for member in sorted(names):
        if member.startswith("_") or member in leave_out or member not in vars(module):
            continue
        value = vars(module)[member]
        if value is None or inspect.ismodule(value) or inspect.isclass(value) or callable(value):
            continue
        out[member] = len(repr(value)) > 80
    return out


def _commented(name: str) -> set[str]:
    """The module-level names with a ``#:`` doc comment or a docstring after them."""
    from sphinx.pycode import ModuleAnalyzer

    try:
        docs = ModuleAnalyzer.for_module(name).find_attr_docs()
    except Exception:  # a module without source: nothing documented by comment
        return set()
    return {attr for scope, attr in docs if scope == ""}


def _titled(app: Sphinx, docname: str, source: list[str]) -> None:
    """A results page an experiment script wrote without a title gets one from its file name."""
    text = source[0]
    if docname.startswith("results/") and not re.match(r"\s*(\(.*\)=\s*)?# ", text):
        title = docname.removeprefix("results/").replace("history/", "")  # mpjpe/dct_mlp, s11_protocol_dct_mlp
        source[0] = f"# `{title}`\n\n{text}"


def generate_api_pages(app: Sphinx) -> None:
    out = Path(app.srcdir) / "api"
    modules = public_modules()
    leave_out = _owners(modules)
    wanted = set()
    for name in modules:
        path = out / f"{name}.rst"
        wanted.add(path)
        data = _module_data(name, leave_out[name])
        lines = [f"``{name}``", "=" * (len(name) + 4), "", f".. automodule:: {name}"]
        if leave_out[name] or data:
            lines.append(f"   :exclude-members: {', '.join(sorted(leave_out[name] | set(data)))}")
        commented = _commented(name)
        for member, long_value in data.items():
            if member in commented:
                lines += ["", f".. autodata:: {name}.{member}"] + (["   :no-value:"] if long_value else [])
            else:  # no doc comment: autodoc would show the value's type's docstring (ndarray's)
                value = vars(importlib.import_module(name))[member]
                lines += ["", f".. py:data:: {name}.{member}"]
                if not long_value:
                    lines.append(f"   :value: {value!r}")
        _write(path, "\n".join(lines) + "\n")
    for stale in out.glob("*.rst"):
        if stale not in wanted:
            stale.unlink()


# --- references by a name the docstring's module sees -----------------------------------------


def _resolve_path(path: str) -> Any:
    """The object a dotted path names (a module, then attributes), or None."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for part in parts[i:]:
                obj = getattr(obj, part)
        except AttributeError:
            return None
        return obj
    return None


def _lookup(path: str, context: list[str]) -> Any:
    for base in context:
        obj = _resolve_path(f"{base}.{path}")
        if obj is not None:
            return obj
    return None


def resolve_by_import(app: Sphinx, env, node, contnode):
    """A ``:class:`Name``` the documented module imports (``EvaluationResult`` in a module that
    does ``from .results import EvaluationResult``) resolves to where ``Name`` is documented."""
    if node.get("refdomain") != "py":
        return None
    from sphinx.util.nodes import make_refnode

    target = node["reftarget"].lstrip(".~")
    module = node.get("py:module") or ""
    context = [f"{module}.{node['py:class']}"] if node.get("py:class") and module else []
    if context:  # a class documented on its package's page reads its defining module's names
        home = getattr(_resolve_path(context[0]), "__module__", None)
        context += [home] if isinstance(home, str) else []
    parts = module.split(".")
    context += [".".join(parts[:i]) for i in range(len(parts), 0, -1)] if module else []
    context += list(PACKAGES)
    obj = _lookup(target, context)
    if obj is None:
        obj = _resolve_path(target)
    if obj is None:
        return None
    domain = env.get_domain("py")
    names = []
    if inspect.ismodule(obj):
        names.append(obj.__name__)
    elif hasattr(obj, "__qualname__") and hasattr(obj, "__module__"):
        names.append(f"{obj.__module__}.{obj.__qualname__}")
    last = target.split(".")[-1]
    names += [n for n in domain.objects if n.endswith("." + last)]
    for name in names:
        entry = domain.objects.get(name)
        if entry is None:
            continue
        if name not in names[:1] and _resolve_path(name) is not obj:
            continue
        return make_refnode(app.builder, node.get("refdoc", ""), entry.docname, entry.node_id, contnode, name)
    return None


def _attribute_docstrings_as_written() -> None:
    """Napoleon reads an attribute's docstring ``"xxx: yyy"`` as ``type: description``; these
    docstrings are sentences (``(B, 50, 99) frames: ...``), so they are kept as written."""
    from sphinx.ext.napoleon.docstring import GoogleDocstring

    GoogleDocstring._parse_attribute_docstring = lambda self: self._consume_to_end()  # type: ignore[method-assign]


def generate(app: Sphinx) -> None:
    generate_env_pages(app)
    generate_api_pages(app)


def setup(app: Sphinx) -> dict[str, Any]:
    app.connect("builder-inited", generate)
    app.connect("autodoc-process-docstring", _process_docstring, priority=400)
    app.connect("missing-reference", resolve_by_import)
    app.connect("source-read", _titled)
    _attribute_docstrings_as_written()
    return {"parallel_read_safe": True, "version": "1"}
