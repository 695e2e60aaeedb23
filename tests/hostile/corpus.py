"""Hostile inputs, round 4 (issue 28): a re-runnable corpus of cases, each a set of files
and a command line, run in a child process (`run_case`) under a memory limit and a
timeout, with what docs/promises.md promises checked: the exit status (2 for bad input,
1 for a fault after the start), one line of at most 200 characters on stderr naming the
problem, no traceback, no internal error, and nothing written beside the inputs.

``scripts/hostile_corpus.py`` runs them all and prints a tally; tests/test_hostile4.py
runs the fast ones (``slow`` cases are marked so)."""

from __future__ import annotations

import contextlib
import os
import resource
import socket
import stat
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
MAX_LINE = 200
MEMORY_LIMIT = 3 << 30  # address space of the child, bytes: a bomb ends here, not in swap
RSS_LIMIT = 1.5e9  # the peak resident memory a refused case may reach, bytes
Files = dict[str, "bytes | str | Callable[[Path], None]"]


@dataclass(frozen=True)
class Case:
    """One hostile input: ``files`` written into a fresh folder (a value is the file's
    bytes or text, or a function writing it), then ``apf-robot ARGV`` run there (``{d}``
    in an argument is the folder)."""

    name: str
    family: str
    files: Files
    argv: tuple[str, ...]
    words: str  # must appear in the one line
    code: int = 2
    env: dict[str, str] = field(default_factory=dict)
    slow: bool = False
    timeout: float = 60.0
    server: str = ""  # "silent" or "http": a peer on {port} that accepts and never speaks


@dataclass(frozen=True)
class Outcome:
    case: Case
    ok: bool
    why: str
    code: int
    line: str
    seconds: float
    peak_rss: float


def _listing(folder: Path) -> dict:
    out = {}
    for p in sorted(folder.rglob("*")):
        st = os.lstat(p)
        out[str(p.relative_to(folder))] = (stat.S_IFMT(st.st_mode), st.st_size, st.st_mtime_ns)
    return out


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    os.setsid()


def run_case(case: Case) -> Outcome:
    """Run ``case`` in a fresh folder; ``ok`` when every promise holds."""
    with tempfile.TemporaryDirectory(prefix="hostile4-") as tmp:
        d = Path(tmp)
        for name, content in case.files.items():
            p = d / name
            p.parent.mkdir(parents=True, exist_ok=True)
            if callable(content):
                content(p)
            elif isinstance(content, bytes):
                p.write_bytes(content)
            else:
                p.write_text(content)
        before = _listing(d)
        with _peer(case.server) as port:
            return _run(case, d, tmp, before, port)


@contextlib.contextmanager
def _peer(kind: str):
    """A listening socket on a free loopback port that accepts and says nothing
    (``silent``) or answers like a web server (``http``); yields its port (0 for none)."""
    if not kind:
        yield 0
        return
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    held: list[socket.socket] = []
    stop = threading.Event()

    def serve() -> None:
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            held.append(conn)
            if kind == "http":
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield srv.getsockname()[1]
    finally:
        stop.set()
        thread.join()
        for c in held:
            c.close()
        srv.close()


def _run(case: Case, d: Path, tmp: str, before: dict, port: int) -> Outcome:
    if True:
        env = {**os.environ, "PYTHONPATH": str(ROOT), "APF_ROBOT_PROGRESS_S": "1000", **case.env}
        argv = [a.replace("{d}", tmp).replace("{port}", str(port)) for a in case.argv]
        t = time.monotonic()
        proc = subprocess.Popen(
            [sys.executable, "-m", "apf_robot", *argv],
            cwd=tmp,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            preexec_fn=_limit,
        )
        chunks: list[bytes] = []
        reader = threading.Thread(target=lambda: chunks.append(proc.stderr.read()))
        sink = threading.Thread(target=proc.stdout.read)
        reader.start()
        sink.start()
        status, usage = 0, None
        while time.monotonic() - t < case.timeout:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            time.sleep(0.05)
        else:
            os.killpg(proc.pid, 9)
            os.wait4(proc.pid, 0)
            reader.join()
            sink.join()
            return Outcome(case, False, f"no exit in {case.timeout:g} s", -9, "", case.timeout, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        reader.join()
        sink.join()
        seconds = time.monotonic() - t
        peak = usage.ru_maxrss * 1024.0 if usage else 0.0
        err_bytes = chunks[0] if chunks else b""
        err = err_bytes.decode("utf-8", "replace")
        lines = err.strip().splitlines()
        line = lines[0] if lines else ""
        why = ""
        if proc.returncode != case.code:
            why = f"exit {proc.returncode}, not {case.code}"
        elif len(lines) != 1:
            why = f"{len(lines)} lines on stderr"
        elif len(line) > MAX_LINE:
            why = f"a line of {len(line)} characters"
        elif "Traceback" in err or "internal error" in line:
            why = "an internal error"
        elif case.words not in line:
            why = f"the line lacks {case.words!r}"
        elif _listing(d) != before:
            why = "a file was written or changed"
        elif peak > RSS_LIMIT:
            why = f"a peak of {peak / 1e6:.0f} MB"
        return Outcome(case, not why, why, proc.returncode, line, seconds, peak)


# ----------------------------------------------------------------------- file makers


def pgm(pixels: np.ndarray) -> bytes:
    h, w = pixels.shape
    return f"P5\n{w} {h}\n255\n".encode() + pixels.astype(np.uint8).tobytes()


def room(h: int = 40, w: int = 60) -> np.ndarray:
    a = np.full((h, w), 254, np.uint8)
    a[[0, -1], :] = 0
    a[:, [0, -1]] = 0
    return a


ROOM = pgm(room())  # 60x40 pixels of 5 cm: 3 m x 2 m


def map_yaml(**keys: str) -> str:
    base = {
        "image": "m.pgm",
        "resolution": "0.05",
        "origin": "[0.0, 0.0, 0.0]",
        "negate": "0",
        "occupied_thresh": "0.65",
        "free_thresh": "0.196",
    }
    base.update(keys)
    return "".join(f"{k}: {v}\n" for k, v in base.items())


def world(table: str = "", name: str = "w") -> str:
    body = table or 'yaml = "m.yaml"\nstart = [0.5, 0.5]\ngoal = [2.5, 1.5]'
    return f'name = "{name}"\n[occupancy]\n{body}\n'


def map_case(name: str, words: str, yaml_text: str | None = None, table: str = "", **kw) -> Case:
    files: Files = {"m.pgm": ROOM, "w.toml": world(table)}
    files["m.yaml"] = yaml_text if yaml_text is not None else map_yaml()
    return Case(name, kw.pop("family", "map numbers"), files, ("info", "w.toml"), words, **kw)


def bomb(levels: int = 9) -> str:
    """A "billion laughs": each level's list holds nine aliases of the one before."""
    lines = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    return "\n".join(lines)


def bomb_yaml(key: str) -> str:
    return bomb() + "\n" + map_yaml(**{key: "*a8"})


BIG = "9" * 401


def png_header(w: int, h: int, color: int = 0, depth: int = 8) -> bytes:
    """A PNG of a ``w`` x ``h`` header and no pixels: what a decompression bomb's first
    bytes look like."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", w, h, depth, color, 0, 0, 0)
    idat = zlib.compress(b"\0" * 64)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def image_case(name: str, image: bytes, words: str, ext: str = "png", **kw) -> Case:
    table = (
        f'image = "m.{ext}"\nresolution = 0.05\norigin = [0, 0, 0]\n'
        "start = [0.5, 0.5]\ngoal = [2.5, 1.5]"
    )
    files: Files = {f"m.{ext}": image, "w.toml": world(table)}
    return Case(name, "image header", files, ("info", "w.toml"), words, **kw)


def field_file(**change) -> Callable[[Path], None]:
    """A writer of a field file for the bundled ``u_trap`` as ``--save-field`` writes it
    (every state's potential 1.0, the goal 0), with the arrays in ``change`` replaced."""

    def write(path: Path) -> None:
        import io

        from apf_robot.files.fields import world_identity
        from apf_robot.maze.world import load_world

        w = load_world("u_trap")
        n = w.shape[0] * w.shape[1]
        arrays = {
            "version": np.array([2], dtype=np.int64),
            "mantissa": np.ones(n),
            "exponent": np.zeros(n, dtype=np.int64),
            "shape": np.array([1, *w.shape], dtype=np.int64),
            "world": np.array("u_trap"),
            "identity": np.array(world_identity(w.cells)),
        }
        for k, v in change.items():
            arrays[k] = v(n) if callable(v) else v
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        path.write_bytes(buf.getvalue())

    return write


def cases() -> list[Case]:
    out: list[Case] = []
    # --- the YAML alias bomb, in every key, and the YAML's other strictness
    for key in ("origin", "image", "mode", "negate", "occupied_thresh", "free_thresh"):
        out.append(map_case(f"yaml bomb in {key}", "anchor (&name)", bomb_yaml(key), family="yaml"))
    out.append(map_case("yaml alias alone", "alias (*name)", map_yaml(mode="*m"), family="yaml"))
    out.append(map_case("yaml anchor alone", "anchor", map_yaml(mode="&m trinary"), family="yaml"))
    out.append(
        map_case(
            "yaml duplicate key", "given twice", map_yaml() + "resolution: 0.1\n", family="yaml"
        )
    )
    deep = "[" * 20_000 + "]" * 20_000
    out.append(
        map_case("yaml origin 20000 deep", "nested more than", map_yaml(origin=deep), family="yaml")
    )
    out.append(
        map_case("yaml 5000-digit int", "m.yaml", map_yaml(resolution="9" * 5000), family="yaml")
    )
    out.append(
        map_case(
            "yaml key 100K chars", "m.yaml", map_yaml() + "k" * 100_000 + ": 1\n", family="yaml"
        )
    )
    out.append(
        map_case(
            "yaml python tag",
            "m.yaml",
            map_yaml(mode="!!python/object:os.system ls"),
            family="yaml",
        )
    )
    out.append(map_case("yaml a list", "must be a mapping", "- 1\n- 2\n", family="yaml"))
    out.append(
        map_case(
            "yaml a key that is a list", "m.yaml", map_yaml() + "? [1, 2]\n: 3\n", family="yaml"
        )
    )
    out.append(
        map_case(
            "yaml binary",
            "m.yaml",
            "\x00\x01\x02\xff".encode("latin-1").decode("latin-1"),
            family="yaml",
        )
    )
    # --- extreme numbers in the YAML
    for key, value, words in [
        ("resolution", "1e9", "'resolution' must be in"),
        ("resolution", "1.0e9", "'resolution' must be in"),
        ("resolution", "1e-300", "'resolution' must be in"),
        ("resolution", BIG, "'resolution' must be in"),
        ("resolution", "-" + BIG, "'resolution' must be in"),
        ("resolution", ".nan", "'resolution' must be in"),
        ("resolution", ".inf", "'resolution' must be in"),
        ("origin", "[1e308, 0, 0]", "'origin' must be"),
        ("origin", "[0, -1e308, 0]", "'origin' must be"),
        ("origin", f"[{BIG}, 0, 0]", "'origin' must be"),
        ("origin", "[0, 0, 1e308]", "'origin' must be"),
        ("origin", "[.nan, 0, 0]", "'origin' must be"),
        ("origin", "[" + ", ".join(["0"] * 300_000) + "]", "characters)"),
        ("occupied_thresh", BIG, "'occupied_thresh' must be in"),
        ("free_thresh", "-1e308", "'free_thresh' must be in"),
        ("negate", BIG, "'negate' must be 0 or 1"),
        ("mode", "x" * 5000, "characters)"),
        ("image", "x" * 5000, "m.yaml"),
    ]:
        out.append(map_case(f"yaml {key} {value[:20]}", words, map_yaml(**{key: value})))
    # --- extreme numbers in the world's table
    base = 'yaml = "m.yaml"\n'
    for extra, words in [
        ("start = [1e308, 0.5]\ngoal = [2.5, 1.5]", "'start' must be"),
        (f"start = [{BIG}, 0.5]\ngoal = [2.5, 1.5]", "w.toml"),
        ("start = [0.5, 0.5]\ngoal = [2.5, -1e308]", "'goal' must be"),
        ("start = [0.5, 0.5]\ngoal = [2.5, 1.5]\ninflation = 100", "inflation"),
        ("start = [0.5, 0.5]\ngoal = [2.5, 1.5]\ninflation = 1.5", "inflation"),
        ("start = [0.5, 0.5]\ngoal = [2.5, 1.5]\ncell = 1000", "cell"),
        ("start = [0.5, 0.5]\ngoal = [2.5, 1.5]\ncell = 3.0", "cell"),
        ("start = [0.5, 0.5]\ngoal = [2.5, 1.5]\ncell = 1e-300", "cell"),
        ("start = [0.5, 0.5]\ngoal = [0.55, 0.55]", "same planning cell"),
        (
            "start = [0.5, 0.5]\ngoal = [2.5, 1.5]\nkey = [1.5, 1.0]\n"
            "door = [-1e308, -1e308, 1e308, 1e308]",
            "'door' must be",
        ),
        (
            "start = [0.5, 0.5]\ngoal = [2.5, 1.5]\nkey = [1.5, 1.0]\ndoor = [0, 0, 1e300, 1e300]",
            "'door' must be",
        ),
        ("start = " + "[" * 5000 + "]" * 5000 + "\ngoal = [2.5, 1.5]", "w.toml"),
        ("start = [" + ", ".join(["0.5"] * 300_000) + "]\ngoal = [2.5, 1.5]", "characters)"),
    ]:
        label = " ".join(extra.split("\n"))[:70]
        out.append(map_case(f"table {label}", words, table=base + extra))
    # --- field files: crafted exponents and names, a run that reaches the exponent's limit
    top = 2**62
    for name, change, words in [
        ("an exponent past the limit", {"exponent": lambda n: np.full(n, top + 1)}, "limit 2^62"),
        ("an exponent at int64's top", {"exponent": lambda n: np.full(n, 2**63 - 1)}, "limit"),
        ("a negative exponent", {"exponent": lambda n: np.full(n, -5)}, "canonical"),
        ("a float version", {"version": np.array([2.0])}, "float64, not a 1-D array of whole"),
        ("the identity as an array", {"identity": np.array(["abc"])}, "not one text"),
        ("the world name as an array", {"world": np.array(["u", "t"])}, "not one text"),
        ("a name of 5000 characters", {"world": np.array("n" * 5000)}, "more than"),
        ("another world's identity", {"identity": np.array("0" * 64)}, "another world"),
        ("a NaN mantissa", {"mantissa": lambda n: np.full(n, np.nan)}, "NaN"),
        ("a shape of 2^62 cells", {"shape": np.array([1, 2**31, 2**31])}, "world"),
    ]:
        argv = ("run", "u_trap", "--trials", "2", "--load-field", "f.npz")
        out.append(
            Case(f"field {name}", "field files", {"f.npz": field_file(**change)}, argv, words)
        )

    def near_top(n: int) -> dict:
        rng = np.random.default_rng(0)
        return 2.0 ** rng.uniform(250, 255, n)

    for mode in ("grid", "continuous"):
        out.append(Case(
            f"field at the limit, learnt further ({mode})", "field files",
            {"f.npz": field_file(mantissa=near_top, exponent=lambda n: np.full(n, top))},
            ("run", "u_trap", "--mode", mode, "--trials", "2", "--fill-speed", "1000",
             "--load-field", "f.npz", "--save-field", "o.npz", "--out", "o.json"),
            "exponent's limit (2^62)", code=1, slow=mode == "continuous"))  # fmt: skip
    # --- the same map bombs through a sweep
    for name, yaml_text, words in [
        ("a bomb", bomb_yaml("origin"), "anchor"),
        ("a duplicate key", map_yaml() + "resolution: 0.1\n", "given twice"),
        ("1e308 in origin", map_yaml(origin="[1e308, 0, 0]"), "'origin' must be"),
    ]:
        files: Files = {"m.pgm": ROOM, "w.toml": world(), "m.yaml": yaml_text,
                        "s.toml": 'worlds = ["w.toml"]\nseeds = [0]\ntrials = 1\n'}  # fmt: skip
        out.append(
            Case(
                f"sweep with {name}",
                "yaml",
                files,
                ("sweep", "s.toml", "--out", "r.parquet"),
                words,
            )
        )
    # --- a world file's own tables: huge keys, numbers and lists are echoed cut
    grid = 'map = """\n#####\n#S.G#\n#####\n"""\n'
    for name, body, words in [
        ("a 100K-character key", grid + "[field]\n" + "k" * 100_000 + " = 1\n", "characters)"),
        ("a 5000-digit rho0", grid + "[field]\nrho0 = " + "9" * 5000 + "\n", "w.toml"),
        ("a 401-digit rho0", grid + "[field]\nrho0 = " + BIG + "\n", "w.toml"),
        ("rho0 1e308", grid + "[field]\nrho0 = 1e308\n", "rho0"),
        ("rho0 nan", grid + "[field]\nrho0 = nan\n", "rho0"),
        ("a 300,000-element rho0", grid + "[field]\nrho0 = [" + "1," * 300_000 + "]\n", "w.toml"),
        (
            "a 100K-character name",
            'name = "' + "n" * 100_000 + '"\n' + grid + "[field]\nrho0 = -1\n",
            "rho0",
        ),
        ("a 100K-character table", grid + "[" + "t" * 100_000 + "]\n", "characters)"),
        (
            "an array nested 5000 deep",
            grid + "[field]\nrho0 = " + "[" * 5000 + "]" * 5000 + "\n",
            "w.toml",
        ),
        (
            "a 100K-character map row",
            'map = """\n' + "#" * 100_000 + '\n#S.G#\n#####\n"""\n',
            "w.toml",
        ),
    ]:
        out.append(
            Case(f"world {name}", "world tables", {"w.toml": body}, ("info", "w.toml"), words)
        )
    # --- the command line: options, seeds, environment variables, outputs
    ok = {"w.toml": 'map = """\n#####\n#S.G#\n#####\n"""\n'}
    for name, argv, words in [
        ("--out of 5000 bytes", ("run", "w.toml", "--out", "a/" * 2500 + "r.json"), "bytes"),
        ("--out a 300-byte name", ("run", "w.toml", "--out", "r" * 300 + ".json"), "bytes"),
        ("--save-field of 5000 bytes", ("run", "w.toml", "--save-field", "b/" * 2500), "bytes"),
        ("an abbreviated option", ("run", "w.toml", "--tri", "3"), "unrecognized"),
        ("an abbreviated --out", ("run", "w.toml", "--ou", "r.json"), "unrecognized"),
        ("trials 0", ("run", "w.toml", "--trials", "0"), "--trials"),
        ("trials full-width", ("run", "w.toml", "--trials", "\uff13"), "plain digits"),
        ("trials Arabic-Indic", ("run", "w.toml", "--trials", "\u0663"), "plain digits"),
        ("trials with spaces", ("run", "w.toml", "--trials", " 3 "), "plain digits"),
        ("trials 1_0", ("run", "w.toml", "--trials", "1_0"), "plain digits"),
        ("trials +3", ("run", "w.toml", "--trials", "+3"), "plain digits"),
        ("trials of 5000 digits", ("run", "w.toml", "--trials", "9" * 5000), "characters)"),
        ("seed -1", ("run", "w.toml", "--seed", "-1"), "--seed"),
        ("seed full-width", ("run", "w.toml", "--seed", "\uff11"), "plain digits"),
        ("max-steps 10^30", ("run", "w.toml", "--max-steps", "1" + "0" * 30), "must be between"),
        ("a 100K-character world name", ("run", "x" * 100_000), "characters"),
    ]:
        out.append(Case(f"cli {name}", "command line", dict(ok), argv, words))
    for name, value, words in [
        ("spaces", " 4 ", "APF_ROBOT_MEMORY_GB"),
        ("underscores", "1_000", "APF_ROBOT_MEMORY_GB"),
        ("a sign and an exponent", "+4e0", "APF_ROBOT_MEMORY_GB"),
        ("an Arabic-Indic digit", "\u0664", "U+0664"),
        ("full-width", "\uff14", "U+FF14"),
        ("nan", "nan", "APF_ROBOT_MEMORY_GB"),
        ("a 100K value", "9" * 100_000, "characters)"),
        ("zero", "0", "APF_ROBOT_MEMORY_GB"),
    ]:
        out.append(Case(f"env memory {name}", "environment", dict(ok), ("info", "w.toml"),
                        words, env={"APF_ROBOT_MEMORY_GB": value}))  # fmt: skip
    for name, value in [("spaces", " 5 "), ("underscores", "1_0"), ("inf", "inf"), ("-1", "-1")]:
        out.append(Case(f"env progress {name}", "environment", dict(ok),
                        ("run", "w.toml", "--trials", "2"), "APF_ROBOT_PROGRESS_S",
                        env={"APF_ROBOT_PROGRESS_S": value}))  # fmt: skip
    out.append(Case("env jit ' 1'", "environment", dict(ok), ("run", "w.toml", "--trials", "2"),
                    "APF_ROBOT_JIT", env={"APF_ROBOT_JIT": " 1"}))  # fmt: skip
    # --- MiniGrid ids: only the supported families, each refused with the list
    for env_id, words in [
        ("CarRacing-v3", "families: Empty,"),
        ("phys2d/CartPole-v1", "families: Empty,"),
        ("GymV26Environment-v0", "families: Empty,"),
        ("MiniGrid-WFC-MazeSimple-v0", "families: Empty,"),
        ("MiniGrid-Playground-v0", "families: Empty,"),
        ("MiniGrid-MemoryS7-v0", "families: Empty,"),
        ("MiniGrid-Empty-4x4-v9", "no such environment"),
        ("MiniGrid-" + "x" * 100_000, "100,009 characters"),
        ("", "families: Empty,"),
        ("MiniGrid-Empty\n-5x5-v0", "families: Empty,"),
    ]:
        out.append(Case(f"minigrid {env_id[:30]!r}", "minigrid ids", {},
                        ("minigrid", env_id, "--trials", "2"), words))  # fmt: skip
    for seeds, words in [("-1", "at least 0"), ("3-1", "low-high"), ("0,0", "distinct")]:
        argv = ("minigrid", "MiniGrid-Empty-5x5-v0", "--seeds", seeds)
        out.append(Case(f"minigrid seeds {seeds}", "minigrid ids", {}, argv, words))
    sweep10 = {"s.toml": 'worlds = ["u_trap"]\nseeds = [0,1,2,3,4,5,6,7,8,9]\ntrials = 1\n'}
    sweep300 = {"s.toml": f'worlds = ["u_trap"]\nseeds = {list(range(300))}\ntrials = 1\n'}
    for workers, gb, spec_files in [
        ("8", "0.5", sweep10),
        ("32", "1", sweep10),
        ("256", "8", sweep300),
    ]:
        out.append(Case(f"sweep --workers {workers} at {gb} GB", "environment", dict(spec_files),
                        ("sweep", "s.toml", "--workers", workers, "--out", "r.parquet"),
                        "worker processes", env={"APF_ROBOT_MEMORY_GB": gb}))  # fmt: skip
    # --- schedulers
    spec = {"s.toml": 'worlds = ["u_trap"]\nseeds = [0]\ntrials = 1\n'}
    for name, address, words, code, server in [
        ("a silent port", "tcp://127.0.0.1:{port}", "sent nothing within", 1, "silent"),
        ("a web server", "tcp://127.0.0.1:{port}", "is not a Dask scheduler", 1, "http"),
        ("inproc", "inproc://127.0.0.1/1/1", "not supported", 2, ""),
        ("ws scheme", "ws://127.0.0.1:8786", "not supported", 2, ""),
        ("ucx scheme", "ucx://127.0.0.1:8786", "not supported", 2, ""),
        ("port 0", "tcp://127.0.0.1:0", "not a scheduler address", 2, ""),
        ("port 65536", "tcp://127.0.0.1:65536", "not a scheduler address", 2, ""),
        ("a 5000-char host", "tcp://" + "h" * 5000 + ":8786", "characters)", 2, ""),
        ("a newline", "tcp://127.0.0.1:8786\nx", "not a scheduler address", 2, ""),
        ("an empty address", "", "not a scheduler address", 2, ""),
    ]:
        out.append(Case(f"scheduler {name}", "schedulers", dict(spec),
                        ("sweep", "s.toml", "--scheduler", address, "--out", "r.parquet"),
                        words, code=code, server=server, timeout=40))  # fmt: skip
    # --- image headers: refused from the header, before Pillow decodes (no warning)
    for w, h, words in [
        (20_000, 9_000, "budget"),  # 180 M pixels: past Pillow's warning
        (20_000, 20_000, "budget"),  # past Pillow's DecompressionBombError
        (2**31 - 1, 2**31 - 1, "budget"),
        (100_000, 1, "leaves no free cell"),  # a strip one pixel high
        (0, 0, "m.png"),
    ]:
        out.append(image_case(f"png header {w}x{h}", png_header(w, h), words))
    out.append(image_case("pgm header 30000x30000", b"P5\n30000 30000\n255\n", "budget", "pgm"))
    out.append(
        image_case("pgm header 16-bit", b"P5\n60 40\n65535\n" + b"\0" * 4800, "m.pgm", "pgm")
    )
    out.append(image_case("pgm truncated", b"P5\n60 40\n255\n" + b"\0" * 100, "m.pgm", "pgm"))
    out.append(
        image_case("pgm header 10^30 wide", b"P5\n" + b"9" * 30 + b" 40\n255\n", "m.pgm", "pgm")
    )
    out.append(image_case("png 16-bit grey", png_header(60, 40, 0, 16), "m.png"))
    out.append(image_case("not an image", b"GIF89a" + b"\0" * 50, "m.png"))
    out.append(image_case("empty file", b"", "m.png"))
    return out
