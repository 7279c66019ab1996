"""Store the example's invariants in tests/data/climber_summary.json, for
tests/test_climber_build.py::test_the_example_builds_the_parts_it_built_before.

Run it when the example changes on purpose, and say in the commit why its parts changed:

    .venv/bin/python tests/store_climber_summary.py "what changed and why"
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(about: str) -> int:
    sys.path.insert(0, str(HERE))
    from fabkernel.designs import run
    from fabkernel.parallel import Workers
    from fabkernel.project import load_project
    from test_climber_build import EXAMPLE, example_summary

    path = HERE / "data" / "climber_summary.json"
    history = json.loads(path.read_text()).get("_about", "") if path.is_file() else ""
    with Workers() as workers:
        summary = example_summary(run(load_project(EXAMPLE), workers=workers))
    summary = {"_about": f"{history} {about}".strip(), **summary}
    path.write_text(json.dumps(summary, indent=1) + "\n")
    print(f"{path}: {len(summary['parts'])} parts, {len(summary['joints'])} joints")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1]))
