"""One-off migration of the stored results' provenance to the typed configurations and the
verifying store (issue #12), run once; kept as the record of what it did.

The redesign changed how a configuration is *represented* (a frozen dataclass per
experiment instead of a hand-written dict; the benchmark's sizes moved into the budget)
and so every configuration hash, but not what runs: run at the smoke budget, the code
before (9b658ab) and after the redesign write bit-identical rows for all ten experiments
(timing metrics aside). No stored number is changed here. For each stored
``results/<experiment>-<budget>.json`` other than the smoke references it

* keeps the old configuration and hash under ``migrated_from``, after checking that the
  old hash is the hash of the old configuration;
* writes the configuration and hash of the current code;
* records the sha256 and row count of the CSV beside it (the CSV is not touched);
* records the numbers hash of the smoke reference ``results/<experiment>-smoke.json``
  as ``smoke_reference``, saying in ``smoke_reference_recorded`` that it was recorded
  afterwards, by this script, not by the run that made the result.

Usage: ``python tools/migrate_provenance.py [RESULTS_DIR]`` (refuses a file it has
already migrated).
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dbc_book import results  # noqa: E402
from dbc_book.experiments import EXPERIMENTS  # noqa: E402
from dbc_book.budget import get_budget  # noqa: E402

WHY = ("issue #12: the configuration became a typed, frozen dataclass per experiment "
       "(the benchmark's sizes moved into the budget); its representation and hash "
       "changed, what runs did not: the code before (9b658ab) and after write "
       "bit-identical rows at the smoke budget for every experiment")


def old_hash(config: dict) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


def migrate(json_path: Path, today: str) -> str:
    meta = json.loads(json_path.read_text())
    name, budget_name = meta["experiment"], meta["budget"]
    if "migrated_from" in meta or "csv_sha256" in meta:
        raise SystemExit(f"{json_path} is migrated already")
    if old_hash(meta["config"]) != meta["config_hash"]:
        raise SystemExit(f"{json_path}: its config_hash is not its configuration's")
    config = EXPERIMENTS[name].config.from_budget(get_budget(budget_name))
    data = json_path.with_suffix(".csv").read_bytes()
    reference = results.reference_hash(name, json_path.parent)
    if reference is None:
        raise SystemExit(f"no smoke reference for {name}: run `python -m dbc_book "
                         f"reproduce {name} --budget smoke` first")
    out = {**meta,
           "config": results.config_dict(config), "config_hash": results.config_hash(config),
           "migrated_from": {"config": meta["config"], "config_hash": meta["config_hash"],
                             "date": today, "by": "tools/migrate_provenance.py", "why": WHY},
           "csv_sha256": hashlib.sha256(data).hexdigest(),
           "csv_rows": len(data.decode().splitlines()) - 1,
           "smoke_reference": reference,
           "smoke_reference_recorded": (
               f"afterwards, on {today}, by tools/migrate_provenance.py: the result was "
               f"made by commit {str(meta.get('git_commit'))[:12]}, whose smoke-budget "
               "numbers are the reference's (see migrated_from.why)")}
    json_path.write_text(json.dumps(out, indent=2, ensure_ascii=False) + "\n")
    return f"{json_path.name}: {meta['config_hash']} -> {out['config_hash']}"


def main() -> None:
    directory = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "results"
    today = dt.date.today().isoformat()
    for json_path in sorted(directory.glob("*.json")):
        if not json_path.stem.endswith(f"-{results.REFERENCE_BUDGET}"):
            print(migrate(json_path, today))


if __name__ == "__main__":
    main()
