"""Rewrite dotted config reads into typed attribute access (issue 19).

``cfg["body1.hardness"]``, ``cfg.get("body1.hardness")`` and ``prep.config["x.y"]``
become ``cfg.body1.hardness`` / ``prep.config.x.y`` for every key of the run description
(:data:`roughcli.description.SCHEMA`); keys outside it (``sweep.loads``) are left alone.

    python scripts/typed_config_access.py roughcli/runs/areal.py ...   # rewrite in place
    python scripts/typed_config_access.py --check roughcli             # count what is left
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from roughcli.description import SCHEMA  # noqa: E402

KEYS = {f"{t}.{k}" for t, keys in SCHEMA.items() for k in keys}
# a config-valued expression: cfg, config, prep.config, prep.base.config, self.config
PATTERN = re.compile(r"\b((?:\w+\.)*(?:cfg|config))(?:\[\"(\w+\.\w+)\"\]|\.get\(\"(\w+\.\w+)\"\))")
LEFT = re.compile(r"\b(?:cfg|config)(?:\[|\.get\()")


def rewrite(text: str) -> str:
    def sub(m):
        key = m.group(2) or m.group(3)
        return f"{m.group(1)}.{key}" if key in KEYS else m.group(0)

    return PATTERN.sub(sub, text)


def main(argv):
    check = argv[:1] == ["--check"]
    paths = [p for a in argv[check:] for p in (sorted(Path(a).rglob("*.py"))
                                               if Path(a).is_dir() else [Path(a)])]
    total = 0
    for path in paths:
        text = path.read_text()
        if check:
            n = len(LEFT.findall(text))
            total += n
            if n:
                print(f"{path}: {n}")
        else:
            new = rewrite(text)
            if new != text:
                path.write_text(new)
    if check:
        print(f"total: {total}")


if __name__ == "__main__":
    main(sys.argv[1:])
