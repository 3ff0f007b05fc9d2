"""Every code name the docs cite in backticks exists in the tree.

The docs checked are ``docs/*.md``, ``README.md`` and ``CONTRIBUTING.md`` (when present);
``docs/history/`` (the record of what was, names that have since changed included) and
``docs/results/`` (generated run outputs) are not. Inline backtick spans are read; fenced
code blocks are not (they hold commands and output, not names).

Two kinds of span are checked:

- **Paths**: a span with a ``/`` whose first component is a directory at one of the
  bases, a file or a directory alike (so ``ros2_ws/src/belt_common`` and
  ``config/planner.yaml`` are checked, and ``dataset/index.json`` or ``demos/episode_x``,
  paths the user picks, are not), and a bare file name ending in ``.py``
  (``control_law.py``). It must exist relative to one of the bases: the repository root,
  ``docs/``, ``ros2_ws/src/``, a package (``ros2_ws/src/<pkg>/``) or a package's module
  directory (``ros2_ws/src/<pkg>/<pkg>/``). Other bare file names (``policy.yaml``,
  ``pull.csv``) are often the user's outputs and are not checked.
- **Dotted names**: ``a.b.c`` (a trailing ``()`` is dropped), each part a Python
  identifier, the first part one of the workspace's packages. The longest prefix that is
  a module (a package directory or a ``.py`` file) is the module; what follows must be
  a top-level def, class, assignment or import of that module's source, optionally
  followed by one method or attribute of that class (a def or assignment in its body,
  or a ``self.<name> =`` in one of its methods). Sources are parsed with ``ast``: no
  project module is imported, so the test is pure and fast.

Skipped: spans with whitespace (commands, prose), ROS names (starting with ``/`` or
``~``), paths out of the repository (``../shared/DESIGN.md``: a clone need not have its
neighbours), URLs (``://``), globs and placeholders (``*?[]{}<>``), parameter assignments and
option values (``:=``, ``=``), and paths under generated trees (``out/``,
``ros2_ws/install/``, ``ros2_ws/build/``, ``ros2_ws/log/``, ``.venv/``). A dotted name
whose first part is not a workspace package (a parameter such as ``force.upper``, a file
name such as ``policy.yaml``, a class attribute written ``TaskBoard.x``) is not checked.
"""

import ast
import functools
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / 'ros2_ws' / 'src'

WORKSPACE_PACKAGES = (
    'belt_planner', 'hybrid_controller', 'demo_recorder', 'bc_policy', 'sim_bridge',
    'belt_common', 'belt_description', 'belt_bringup', 'belt_experiment', 'belt_client',
)
FILE_EXTENSIONS = (
    '.py', '.md', '.rst', '.yaml', '.yml', '.urdf', '.xml', '.txt', '.json', '.sh', '.cfg',
    '.toml', '.csv', '.png', '.html', '.npz', '.mcap', '.safetensors', '.ini',
)
GENERATED_ROOTS = ('out/', 'ros2_ws/install/', 'ros2_ws/build/', 'ros2_ws/log/', '.venv/')
SKIP_CHARACTERS = set('*?[]{}<>=')
SPAN = re.compile(r'`([^`\n]+)`')
DOTTED = re.compile(r'[A-Za-z_]\w*(\.[A-Za-z_]\w*)+')


def documents():
    """The docs whose names are checked, in a stable order."""
    names = sorted((REPO / 'docs').glob('*.md'))
    names += [REPO / name for name in ('README.md', 'CONTRIBUTING.md') if (REPO / name).exists()]
    return names


def spans(text):
    """(line number, span) for every inline backtick span outside fenced blocks."""
    fenced = False
    for number, line in enumerate(text.splitlines(), start=1):
        if line.lstrip().startswith(('```', '~~~')):
            fenced = not fenced
            continue
        if not fenced:
            for match in SPAN.finditer(line):
                yield number, match.group(1)


def path_bases():
    """Directories a cited path may be relative to."""
    bases = [REPO, REPO / 'docs', SRC]
    for package in sorted(SRC.iterdir()):
        if package.is_dir():
            bases += [package, package / package.name]
    return bases


def is_checked_path(name, bases):
    """Whether a span with a slash names a path of the tree (see the module docstring)."""
    if name.startswith(GENERATED_ROOTS):
        return False
    first = name.split('/', 1)[0]
    return bool(first) and any((base / first).is_dir() for base in bases)


def path_exists(name, bases):
    """Whether the path exists relative to one of the bases."""
    return any((base / name.rstrip('/')).exists() for base in bases)


@functools.cache
def module_names(source_path):
    """Top-level names of a module, and each top-level class's members."""
    tree = ast.parse(source_path.read_text(), filename=str(source_path))
    top, members = set(), {}
    for node in tree.body:
        top.update(defined_names(node))
        if isinstance(node, ast.ClassDef):
            members[node.name] = class_members(node)
    return top, members


def defined_names(node):
    """Names a module- or class-level statement binds."""
    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return {node.name}
    if isinstance(node, ast.Assign):
        return {target.id for target in node.targets if isinstance(target, ast.Name)}
    if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
        return {node.target.id}
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        return {(alias.asname or alias.name).split('.')[0] for alias in node.names}
    return set()


def class_members(class_node):
    """A class's methods, class attributes and ``self.<name>`` assignments."""
    names = set()
    for node in class_node.body:
        names.update(defined_names(node))
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for inner in ast.walk(node):
                targets = []
                if isinstance(inner, ast.Assign):
                    targets = inner.targets
                elif isinstance(inner, (ast.AnnAssign, ast.AugAssign)):
                    targets = [inner.target]
                names.update(
                    target.attr for target in targets
                    if isinstance(target, ast.Attribute)
                    and isinstance(target.value, ast.Name) and target.value.id == 'self')
    return names


def dotted_name_problem(name):
    """None when the dotted name exists, else why not."""
    parts = name.split('.')
    directory = SRC / parts[0] / parts[0]
    if not (directory / '__init__.py').exists():
        return f'no package {parts[0]} (ros2_ws/src/{parts[0]}/{parts[0]}/__init__.py)'
    source = directory / '__init__.py'
    rest = parts[1:]
    while rest:
        if (directory / rest[0] / '__init__.py').exists():
            directory = directory / rest[0]
            source = directory / '__init__.py'
        elif (directory / f'{rest[0]}.py').exists():
            source = directory / f'{rest[0]}.py'
            rest = rest[1:]
            break
        else:
            break
        rest = rest[1:]
    if not rest:
        return None
    top, members = module_names(source)
    where = source.relative_to(REPO)
    if rest[0] not in top:
        return f'{rest[0]!r} is not a module or a top-level name of {where}'
    if len(rest) == 1:
        return None
    if rest[0] not in members:
        return f'{rest[0]!r} in {where} is not a class, so it has no {rest[1]!r}'
    if len(rest) > 2 or rest[1] not in members[rest[0]]:
        return f'{".".join(rest[1:])!r} is not a member of class {rest[0]} in {where}'
    return None


def name_problem(span, bases):
    """None when the span is skipped or names something that exists, else why not."""
    if any(character.isspace() for character in span) or '://' in span:
        return None
    if span.startswith(('/', '~', '../')) or SKIP_CHARACTERS & set(span):
        return None
    if '/' in span:
        if is_checked_path(span, bases) and not path_exists(span, bases):
            return 'no such file or directory'
        return None
    if span.endswith('.py'):
        return None if path_exists(span, bases) else 'no such file'
    if span.endswith(FILE_EXTENSIONS):
        return None
    dotted = span.removesuffix('()')
    if DOTTED.fullmatch(dotted) and dotted.split('.')[0] in WORKSPACE_PACKAGES:
        return dotted_name_problem(dotted)
    return None


def bad_names(path):
    """'doc:line: `name`: why' for each name of one doc that does not exist."""
    bases = path_bases()
    found = []
    for number, span in spans(path.read_text()):
        problem = name_problem(span, bases)
        if problem:
            found.append(f'{path.relative_to(REPO)}:{number}: `{span}`: {problem}')
    return found


def test_the_checker_tells_existing_names_from_missing_ones():
    bases = path_bases()
    assert name_problem('belt_common.messages', bases) is None
    assert name_problem('sim_bridge.belt.ElasticBelt', bases) is None
    assert name_problem('belt_description.task_board.BeltSpec', bases) is None
    assert name_problem('ros2_ws/src/belt_bringup/launch/cell.launch.py', bases) is None
    assert name_problem('config/planner.yaml', bases) is None
    assert name_problem('tests/', bases) is None
    assert name_problem('control_law.py', bases) is None
    assert name_problem('belt_description/config/task_board.yaml', bases) is None
    assert name_problem('no_such_module.py', bases) == 'no such file'
    assert 'ElasticBand' in name_problem('sim_bridge.belt.ElasticBand', bases)
    assert dotted_name_problem('belt_nothing_here.x').startswith('no package')
    assert 'not a member' in dotted_name_problem('sim_bridge.belt.ElasticBelt.no_such_member')
    assert name_problem('sim_bridge/pull_test.py', bases) == 'no such file or directory'
    assert name_problem('../shared/DESIGN.md', bases) is None  # outside the tree
    assert name_problem('belt_experiment.cells', bases) is not None
    for skipped in ('/planner/plan', '~/start', 'force.upper', 'out/experiment/summary.json',
                    'requirements/*.txt', 'demos/episode_x', 'dataset/index.json',
                    'ros2 run sim_bridge sim', 'https://example.org/a.py', '-p seed:=3',
                    'policy.yaml'):
        assert name_problem(skipped, bases) is None, skipped


def test_every_code_name_in_the_docs_exists():
    found = [line for path in documents() for line in bad_names(path)]
    assert not found, f'{len(found)} cited names do not exist:\n' + '\n'.join(found)
