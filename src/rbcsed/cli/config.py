"""``rbcsed config ...``: the workflow configuration, checked and written.

    rbcsed config check [CONFIG.yaml] [--preset P] [--json]      resolve + validate a workflow config
    rbcsed config write-yaml JSON --out FILE                      a JSON document as YAML (the scene section)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rbcsed.cli.common import json_arg


def _cmd_config(args) -> int:
    from rbcsed.pipeline.config import DEFAULT_CONFIG_PATH, load_config

    overrides = {"preset": args.preset} if args.preset else {}
    cfg = load_config(args.config or DEFAULT_CONFIG_PATH, overrides=overrides, base_dir=Path.cwd())
    if args.json:
        print(json.dumps(cfg, sort_keys=True))
    else:
        import yaml

        print(yaml.safe_dump(cfg, sort_keys=False), end="")
        print(f"# config OK: preset {cfg['preset']}, simulate {cfg['simulate']}", file=sys.stderr)
    return 0


def _cmd_write_yaml(args) -> int:
    import yaml

    from rbcsed.pipeline.provenance import write_text_atomic

    write_text_atomic(args.out, yaml.safe_dump(json_arg("document", args.document), sort_keys=False))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("config", help="the workflow configuration: check it, write a section as YAML")
    sub = p.add_subparsers(dest="config_command", metavar="CONFIG_COMMAND")

    c = sub.add_parser("check", help="resolve and validate a workflow config (preset applied, defaults filled)")
    c.add_argument("config", nargs="?", help="config YAML (default: the repository's config/config.yaml)")
    c.add_argument("--preset", help="preset to apply instead of the file's `preset:`")
    c.add_argument("--json", action="store_true", help="print the resolved config as one JSON document")
    c.set_defaults(func=_cmd_config)

    c = sub.add_parser("write-yaml", help="write a JSON document as YAML, atomically")
    c.add_argument("document")
    c.add_argument("--out", required=True)
    c.set_defaults(func=_cmd_write_yaml)
