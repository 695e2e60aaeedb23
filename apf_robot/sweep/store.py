"""A sweep's results table on disk, written as tasks finish and safe to interrupt.

Each finished task's rows go to their own Parquet file in a sidecar folder beside the
output (``RESULTS.parquet.parts/<task id>.parquet``, written to a temporary name and then
renamed), so an interrupted sweep keeps everything that finished. Only when **every** task
of the spec has its rows are they merged into the output, in the spec's task order, written
atomically (Parquet through pyarrow; CSV when the name ends ``.csv``), and the folder
removed. Until then there is no new output: a sweep that was interrupted or had failed
tasks leaves its parts for the next run, and an output that exists is an earlier, complete
one. (The parts folder can be read as one table: ``pyarrow.parquet.read_table(folder)``.)

Resume trusts nothing it finds. A rerun reads the earlier output and every part and keeps
a task's rows only when they are exactly its simulations x trials, each once; a task with
rows missing or repeated, and a part that cannot be read, is dropped (the part deleted) and
run again, and `Store.notes` says so.
"""

from __future__ import annotations

import io
import shutil
from pathlib import Path
from typing import Any

from apf_robot.errors import OutputError
from apf_robot.files.results import check_writable, write_atomic
from apf_robot.sweep.spec import Spec, Task
from apf_robot.sweep.tasks import COLUMNS


def _pa():
    import pyarrow as pa

    return pa


class Store:
    """The results of ``spec`` at ``out`` (see the module docstring).

    Refuses ([`OutputError`][apf_robot.errors.OutputError], before any work) an output that holds
    rows of tasks that are not in ``spec`` or other columns: that is another sweep's table."""

    def __init__(self, out: str | Path, spec: Spec):
        self.out = check_writable(out)
        self.csv = self.out.suffix.lower() == ".csv"
        self.parts = self.out.with_name(self.out.name + ".parts")
        self.spec = spec
        self.order = {t.id: i for i, t in enumerate(spec.tasks)}
        self.tasks = {t.id: t for t in spec.tasks}
        self.notes: list[str] = []  # what resume dropped, and why
        pa = _pa()
        fields = [(name, getattr(pa, kind)()) for name, kind in COLUMNS]
        fields += [(name, pa.float64()) for name in spec.parameters]
        if spec.noise:
            fields.append(("noise", pa.string()))
        self.schema = pa.schema(fields)
        if self.parts.exists() and not self.parts.is_dir():
            raise OutputError(f"{self.parts}: is not a folder; remove it (it holds sweep parts)")
        self._earlier = self._read_earlier()
        self._parts = self._read_parts()

    # ------------------------------------------------------------------- validation

    def _whole(self, task_id: str, table) -> bool:
        """Whether ``table`` (rows of one task) holds each of the task's simulations x
        trials exactly once."""
        task = self.tasks[task_id]
        keys = list(
            zip(
                table.column("simulation").to_pylist(),
                table.column("trial").to_pylist(),
                strict=True,
            )
        )
        want = {(s, t) for s in range(1, task.simulations + 1) for t in range(1, task.trials + 1)}
        return len(keys) == len(want) and set(keys) == want

    def _read_earlier(self):
        """The output's rows from an earlier run, checked to belong to this sweep; a task
        whose rows are not whole is dropped (and runs again)."""
        if not self.out.exists():
            return None
        try:
            if self.csv:
                from pyarrow import csv

                opts = csv.ConvertOptions(column_types=self.schema)
                table = csv.read_csv(self.out, convert_options=opts)
            else:
                import pyarrow.parquet as pq

                table = pq.read_table(self.out)
        except Exception as exc:  # noqa: BLE001 - any unreadable file is the same error
            raise OutputError(
                f"{self.out}: exists but is not a sweep table ({type(exc).__name__}: {exc}); "
                "pick another --out or remove it"
            ) from None
        if table.schema.names != self.schema.names:
            raise OutputError(
                f"{self.out}: holds another sweep's table (columns {table.schema.names}); pick "
                "another --out or remove it"
            )
        ids = table.column("task").to_pylist()
        foreign = set(ids) - set(self.order)
        if foreign:
            raise OutputError(
                f"{self.out}: holds rows of {len(foreign)} task(s) that are not in this "
                "spec (another sweep, or an edited world or spec); pick another --out or "
                "remove it"
            )
        table = table.cast(self.schema)
        import pyarrow.compute as pc

        keep, broken = [], []
        for task_id in dict.fromkeys(ids):
            rows = table.filter(pc.equal(table.column("task"), task_id))
            (keep if self._whole(task_id, rows) else broken).append(task_id)
        if broken:
            self.notes.append(
                f"{self.out}: {len(broken)} task(s) had rows missing or repeated; they run again"
            )
            table = table.filter(pc.is_in(table.column("task"), _pa().array(keep, _pa().string())))
        return table

    def _read_parts(self) -> dict[str, Any]:
        """Every whole part of a task of this spec that the output does not hold, by task
        id; a part that cannot be read, or whose rows are not whole, is deleted (its task
        runs again). Parts of tasks not in this spec are left alone and not used."""
        import pyarrow.parquet as pq

        have = set() if self._earlier is None else set(self._earlier.column("task").to_pylist())
        parts: dict[str, Any] = {}
        if not self.parts.is_dir():
            return parts
        for p in sorted(self.parts.glob("*.parquet")):
            if p.stem not in self.order or p.stem in have:
                continue
            try:
                table = pq.read_table(p).cast(self.schema)
                ok = set(table.column("task").to_pylist()) == {p.stem} and self._whole(
                    p.stem, table
                )
                why = "its rows are not the task's, each once"
            except Exception as exc:  # noqa: BLE001 - a corrupt part is redone, whatever the fault
                ok, why = False, f"it cannot be read: {type(exc).__name__}"
            if ok:
                parts[p.stem] = table
            else:
                p.unlink(missing_ok=True)
                self.notes.append(f"{p}: dropped ({why}); its task runs again")
        return parts

    # ---------------------------------------------------------------------- writing

    def finished(self) -> set[str]:
        """Ids of the tasks whose whole rows are stored (in the output or as parts)."""
        done = set(self._parts)
        if self._earlier is not None:
            done |= set(self._earlier.column("task").to_pylist())
        return done

    def complete(self) -> bool:
        """Whether every task of the spec has its rows stored."""
        return self.finished() >= set(self.order)

    def write_part(self, task: Task, rows: list[dict]) -> None:
        """Store one finished task's rows (atomically: a reader never sees half a part)."""
        import pyarrow.parquet as pq

        table = _pa().Table.from_pylist(rows, schema=self.schema)
        self.parts.mkdir(exist_ok=True)
        buf = io.BytesIO()
        pq.write_table(table, buf)
        write_atomic(self.parts / f"{task.id}.parquet", buf.getvalue())
        self._parts[task.id] = table

    def rows(self) -> int:
        """How many rows are stored."""
        n = 0 if self._earlier is None else self._earlier.num_rows
        return n + sum(t.num_rows for t in self._parts.values())

    def table(self):
        """Every stored row, in the spec's task order, then by simulation and trial."""
        pa = _pa()
        tables = [] if self._earlier is None else [self._earlier]
        tables += list(self._parts.values())
        if not tables:
            return self.schema.empty_table()
        table = pa.concat_tables(tables)
        rank = pa.array([self.order[t] for t in table.column("task").to_pylist()], pa.int64())
        table = table.append_column("_rank", rank)
        table = table.sort_by([("_rank", "ascending"), ("simulation", "ascending"),
                               ("trial", "ascending")])  # fmt: skip
        return table.drop_columns(["_rank"])

    def consolidate(self) -> int:
        """Write every stored row to the output (atomically), then drop the parts folder.
        Only for a complete sweep (`complete`). Returns the number of rows."""
        if not self.complete():
            raise RuntimeError("consolidate() needs every task's rows")
        table = self.table()
        buf = io.BytesIO()
        if self.csv:
            from pyarrow import csv

            csv.write_csv(table, buf)
        else:
            import pyarrow.parquet as pq

            pq.write_table(table, buf)
        write_atomic(self.out, buf.getvalue())
        self._earlier, self._parts = table, {}
        # the output now holds every part's rows; parts left by a crash here are merged
        # again (by task id, once) by the next run
        shutil.rmtree(self.parts, ignore_errors=True)
        return table.num_rows
