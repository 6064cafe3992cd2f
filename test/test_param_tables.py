"""The README's parameter tables are the specs' (tools/param_tables.py renders them)."""
import importlib.util
import os

from agro_common.robot_model import ROBOT_PARAMS

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HEADER = '| parameter | type | default | range | meaning |'


def _tool():
    spec = importlib.util.spec_from_file_location(
        'param_tables', os.path.join(REPO, 'tools', 'param_tables.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_readme_tables_match_the_specs():
    tool = _tool()
    with open(os.path.join(REPO, 'README.md'), encoding='utf-8') as f:
        text = f.read()
    lines = text.split('\n')
    marked = tool.readme_tables(text)
    for key, start, end in marked:
        assert '\n'.join(lines[start:end]) == tool.render(key), \
            f'README table {key} is stale: python tools/param_tables.py --write README.md'
    # a table in the specs' format without its marker could drift unchecked
    starts = {start for _, start, _ in marked}
    for i, line in enumerate(lines):
        if line.strip() == HEADER:
            assert i in starts, f'README.md line {i + 1}: table without a param-table marker'


def test_the_tool_renders_every_robot_parameter_and_finds_a_stale_table():
    tool = _tool()
    table = tool.render('robot')
    for name, spec in ROBOT_PARAMS.items():   # with robot.yaml's values
        assert f'`robot.{name}` | {spec.type} | ' in table
    assert '(required)' not in table and '| 23.59 |' in table
    stale = '# x\n<!-- param-table: robot -->\n' + HEADER + '\n|---|\n| `robot.x` |\n\ntext'
    new = tool.update(stale)
    assert new != stale and table in new and new.endswith('\n\ntext')


def test_the_tool_renders_the_launch_arguments_of_both_launch_files():
    from agro_bringup.graph import LAUNCH_ARGUMENTS
    tool = _tool()
    for graph_name, args in LAUNCH_ARGUMENTS.items():
        table = tool.render(f'launch.{graph_name}')
        for a in args:
            assert f'| `{a.name}` |' in table and a.description in table
