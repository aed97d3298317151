"""Trees nested deeper than the loader allows: one clear error with the chain, never a RecursionError."""

from __future__ import annotations

from pathlib import Path

from autobag_bt.tree.loader import MAX_DEPTH, load_tree, validate_file


def include_chain(folder: Path, files: int) -> Path:
    """``files`` files, each including the next and defining a subtree that uses the next one's."""
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(files):
        last = i == files - 1
        include = "" if last else f"include: [f{i + 1}.yaml]\n"
        child = "{type: ProbeLeaf, gain: 0.5}" if last else f"{{subtree: s{i + 1}}}"
        text = f"version: 1\n{include}subtrees:\n  s{i}: {{type: Inverter, name: Inv{i}, child: {child}}}\n"
        (folder / f"f{i}.yaml").write_text(text + ("tree: {subtree: s0}\n" if i == 0 else ""))
    return folder / "f0.yaml"


def subtree_chain(path: Path, subtrees: int) -> Path:
    """One file of ``subtrees`` subtrees, each an Inverter over a use of the next."""
    lines = ["version: 1", "subtrees:"]
    for i in range(subtrees):
        child = "{type: ProbeLeaf, gain: 0.5}" if i == subtrees - 1 else f"{{subtree: s{i + 1}}}"
        lines.append(f"  s{i}: {{type: Inverter, name: Inv{i}, child: {child}}}")
    path.write_text("\n".join([*lines, "tree: {subtree: s0}"]) + "\n")
    return path


def test_a_chain_of_500_included_subtrees_is_one_error_with_the_include_chain(probes, tmp_path):
    root = include_chain(tmp_path, 500)
    (error,) = validate_file(root)
    assert error.file == str(tmp_path / f"f{MAX_DEPTH - 1}.yaml") and error.key == "include"
    assert error.message.startswith(f"includes nest more than {MAX_DEPTH} files deep: {tmp_path / 'f0.yaml'} -> ")
    assert error.message.endswith(f"-> {tmp_path / f'f{MAX_DEPTH}.yaml'}") and "more)" in error.message


def test_a_chain_of_500_subtrees_in_one_file_is_one_error_with_the_subtree_uses(probes, tmp_path):
    (error,) = validate_file(subtree_chain(tmp_path / "deep.yaml", 500))
    assert f"the tree nests more than {MAX_DEPTH} levels deep after subtree expansion" in error.message
    assert "subtree uses: s0 (" in error.message and f"s{MAX_DEPTH - 1} (" in error.message


def test_subtree_uses_without_nodes_between_them_are_limited_too(probes, tmp_path):
    lines = ["version: 1", "subtrees:", *(f"  s{i}: {{subtree: s{i + 1}}}" for i in range(500))]
    path = tmp_path / "aliases.yaml"
    path.write_text("\n".join([*lines, "  s500: {type: ProbeLeaf, gain: 0.5}", "tree: {subtree: s0}"]) + "\n")
    (error,) = validate_file(path)
    assert f"more than {MAX_DEPTH} subtree uses deep" in error.message


def test_nodes_nested_deeper_than_the_limit_in_one_file(probes, tmp_path):
    node = "{type: ProbeLeaf, gain: 0.5}"
    for i in range(300):
        node = f"{{type: Inverter, name: I{i}, child: {node}}}"
    path = tmp_path / "nested.yaml"
    path.write_text(f"version: 1\ntree: {node}\n")
    errors = validate_file(path)
    assert len(errors) == 1 and f"nest more than {MAX_DEPTH} levels deep" in errors[0].message


def test_a_tree_at_the_limit_loads_and_ticks(probes, tmp_path):
    root = load_tree(subtree_chain(tmp_path / "deep.yaml", MAX_DEPTH - 1))  # 99 Inverters over a leaf
    assert len(list(root.iterate())) == MAX_DEPTH
    root.tick_once()
    assert validate_file(include_chain(tmp_path / "files", MAX_DEPTH - 1)) == []
