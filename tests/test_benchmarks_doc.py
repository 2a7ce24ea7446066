"""docs/benchmarks.md is what benchmarks/render.py writes from the committed JSON and prose, and
every benchmark JSON says where its numbers come from."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _render():
    spec = importlib.util.spec_from_file_location("render", ROOT / "benchmarks" / "render.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_benchmarks_doc_is_generated_from_the_committed_json():
    render = _render()
    assert (ROOT / "docs" / "benchmarks.md").read_text() == render.render(), \
        "docs/benchmarks.md is stale: run `make benchmarks-doc` (python benchmarks/render.py)"


def test_every_benchmark_json_names_its_provenance_and_revision():
    for path in sorted((ROOT / "docs" / "benchmarks").glob("*.json")):
        doc = json.loads(path.read_text())
        assert doc["script"] == path.stem and (ROOT / "benchmarks" / f"{path.stem}.py").is_file()
        if doc["provenance"] == "measured":
            assert len(doc["revision"]) == 40 and doc["timing"]["wall_s"] >= 0, path.name
        else:
            assert doc["provenance"].startswith("transcribed from the "), path.name
