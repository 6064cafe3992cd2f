"""docs/PARAMETERS.md's parameter tables are the specs' (tools/param_tables.py renders them)."""
import importlib.util
import os

from agro_common.robot_model import ROBOT_PARAMS

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PARAMETERS = os.path.join('docs', 'PARAMETERS.md')
HEADER = '| parameter | type | default | range | meaning |'
WRITE = 'python tools/param_tables.py --write docs/PARAMETERS.md'


def _tool():
    spec = importlib.util.spec_from_file_location(
        'param_tables', os.path.join(REPO, 'tools', 'param_tables.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _read(path):
    with open(os.path.join(REPO, path), encoding='utf-8') as f:
        return f.read()


def test_the_parameter_tables_match_the_specs():
    tool = _tool()
    text = _read(PARAMETERS)
    lines = text.split('\n')
    marked = tool.marked_tables(text)
    for key, start, end in marked:
        assert '\n'.join(lines[start:end]) == tool.render(key), \
            f'{PARAMETERS} table {key} is stale: {WRITE}'
    # a table in the specs' format without its marker could drift unchecked
    starts = {start for _, start, _ in marked}
    for i, line in enumerate(lines):
        if line.strip() == HEADER:
            assert i in starts, f'{PARAMETERS} line {i + 1}: table without a param-table marker'


def test_every_node_and_launch_file_has_its_table():
    missing = _tool().missing(_read(PARAMETERS))
    assert not missing, f'{PARAMETERS} has no table for {missing}: {WRITE}'


def test_the_readme_has_no_parameter_table_to_go_stale():
    assert HEADER not in _read('README.md') and 'param-table:' not in _read('README.md')
    assert PARAMETERS in _read('README.md')   # it links them


def test_the_tool_renders_every_robot_parameter_and_finds_a_stale_table():
    tool = _tool()
    table = tool.render('robot')
    for name, spec in ROBOT_PARAMS.items():   # with robot.yaml's values
        assert f'`robot.{name}` | {spec.type} | ' in table
    assert '(required)' not in table and '| 23.59 |' in table
    stale = '# x\n<!-- param-table: robot -->\n' + HEADER + '\n|---|\n| `robot.x` |\n\ntext'
    new = tool.update(stale)
    assert new != stale and table in new and new.endswith('\n\ntext')


def test_write_appends_the_table_of_a_node_the_file_does_not_have_yet(tmp_path):
    tool = _tool()
    path = tmp_path / 'PARAMETERS.md'
    path.write_text('# x\n<!-- param-table: robot -->\n' + HEADER + '\n')
    assert tool.main(['--check', str(path)]) == 1
    assert tool.main(['--write', str(path)]) == 0
    text = path.read_text()
    assert not tool.missing(text) and tool.main(['--check', str(path)]) == 0
    assert '### mode_manager (`mode_manager.yaml`)\n<!-- param-table: mode_manager -->\n' \
        + tool.render('mode_manager') in text


def test_a_file_without_markers_is_refused_and_left_alone(tmp_path, capsys):
    path = tmp_path / 'README.md'
    path.write_text('# AGRO\n')
    assert _tool().main(['--write', str(path)]) == 1
    assert path.read_text() == '# AGRO\n'
    assert 'docs/PARAMETERS.md' in capsys.readouterr().err


def test_the_tool_renders_the_launch_arguments_of_both_launch_files():
    from agro_bringup.graph import LAUNCH_ARGUMENTS
    tool = _tool()
    for graph_name, args in LAUNCH_ARGUMENTS.items():
        table = tool.render(f'launch.{graph_name}')
        for a in args:
            assert f'| `{a.name}` |' in table and a.description in table
