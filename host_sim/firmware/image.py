"""``esostc firmware`` on the host: build the generated sources into an image and measure it.

Steps (``build(cfg, target, out)``):

1. render the controller and ``board_config.h`` (``codegen.firmware.render_sources``; a
   fixed-point controller gets its closed-loop state ranges from ``host_sim.loop.simulate``);
2. configure and build ``firmware/`` with CMake and the target's toolchain file in a temporary
   build folder (``-DBOARD_CONFIG_DIR`` makes the generated ``board_config.h`` replace the
   hand-written defaults of ``firmware/include``);
3. measure it: flash and RAM from the ELF's sections (flash = text + data, RAM = data + bss,
   which includes the linker script's reserved stack), and the worst-case stack of the control
   interrupt (``stack_report``): per-function frames from the ``-fstack-usage`` ``.su`` files
   (every firmware source is compiled with it), the call graph from ``objdump -d`` of the linked
   ELF (``bl``/``b.w`` targets, so newlib's functions are included; for those, which have no
   ``.su``, the frame is read from the prologue: ``push``/``stmdb``/``vpush``/``sub sp``), the one
   indirect call (the tick callback registered with ``hal_timer_start``) from the board table,
   plus the exception frame the core stacks on entry (Cortex-M4F with the FPU context: 26 words +
   alignment; Cortex-M0+: 8 words + alignment);
4. write the controller files, ``board_config.h``, the ELF, BIN, HEX, map, ``stack_usage.txt``
   and ``firmware.json`` (the figures) into DIR with ``codegen.output`` (atomically, with a
   ``.esostc-manifest.json`` of every file's sha256). An existing DIR is replaced only if its
   manifest lists exactly its files, unedited (or with ``--force``).
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from codegen import GENERATOR, output, resources
from codegen.boards import BOARDS, IMAGE_NAMES, Board
from codegen.config import Config, ConfigError
from codegen.emit import CMAKE_LISTS, GeneratedFile
from codegen.errors import BuildError, MissingPackageError
from codegen.experiment_program import PROGRAM_FILE, ExperimentProgram, knot_table
from codegen.firmware import API_HEADER, board_values, check_firmware, firmware_config, render_sources
from codegen.pipeline import number_format
from codegen.targets import TARGETS as PROFILES
from host_sim.loop.simulate import closed_loop_state_ranges
from host_sim.toolchain.elf import section_sizes
from host_sim.toolchain.elf import sizes as elf_sizes


def cpu_flags(target: Board) -> str:
    """The CPU flags of the target's codegen profile (the toolchain file's default: Cortex-M4F)."""
    return " ".join(PROFILES[target.profile or target.name].cpu_flags)


# ------------------------------------------------------------------------------------- build

def _run(cmd: list[str], what: str, cwd: Path | None = None) -> str:
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    except FileNotFoundError as exc:
        raise MissingPackageError(f"firmware build: {what}: {exc.filename} not found (scripts/setup.sh installs "
                                  "it)") from None
    log = proc.stdout + proc.stderr
    if proc.returncode != 0:
        tail = "\n".join(log.strip().splitlines()[-25:])
        raise BuildError(f"firmware build failed at {what} (exit {proc.returncode}):\n{tail}")
    return log


def cmake_build(src_dir: Path, board_dir: Path, build_dir: Path, target: Board, port: str,
                fault_injection: bool = False) -> tuple[Path, str]:
    """Configure and build one image; returns (ELF path, the build log)."""
    firmware = resources.firmware_dir()
    cmd = ["cmake", "-S", str(firmware), "-B", str(build_dir),
           f"-DCMAKE_TOOLCHAIN_FILE={firmware / target.toolchain}", f"-DFIRMWARE_PORT={port}",
           f"-DFW_CPU_FLAGS={cpu_flags(target)}",
           f"-DESOSTC_GENERATED_DIR={src_dir}", f"-DBOARD_CONFIG_DIR={board_dir}",
           f"-DFW_FAULT_INJECTION={'ON' if fault_injection else 'OFF'}"]
    log = _run(cmd, "cmake configure")
    log += _run(["cmake", "--build", str(build_dir)], "cmake --build")
    elf = build_dir / f"{IMAGE_NAMES[port]}.elf"
    if not elf.is_file():
        raise BuildError(f"firmware build: {elf} was not produced")
    return elf, log


def size_figures(elf: Path, target: Board) -> dict:
    """Flash and RAM of the image from its sections (``host_sim.toolchain.elf``: GNU ``size``'s figures)."""
    berkeley = elf_sizes(elf)
    text, data, bss = berkeley["text"], berkeley["data"], berkeley["bss"]
    stack_reserve = section_sizes(elf).get(".stack_reserve", 0)
    return {"text": text, "data": data, "bss": bss, "flash": text + data, "ram": data + bss,
            "stack_reserve": stack_reserve, "ram_static": data + bss - stack_reserve,
            "flash_size": target.flash_size, "ram_size": target.ram_size}


_FUNC_RE = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_CALL_RE = re.compile(r"\s(b[a-z]*(?:\.[nw])?)\s+([0-9a-f]+)\s+<([^>+]+)(\+0x[0-9a-f]+)?>")
_PUSH_RE = re.compile(r"\s(push|push\.w|stmdb(?:\.w)?\s+sp!,)\s*\{([^}]*)\}")
_VPUSH_RE = re.compile(r"\svpush\s*\{([^}]*)\}")
_SUBSP_RE = re.compile(r"\ssub(?:\.w|w)?\s+sp,\s*(?:sp,\s*)?#(\d+)")


def _reg_count(regs: str) -> int:
    n = 0
    for part in regs.split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-")
            n += int(b.strip()[1:]) - int(a.strip()[1:]) + 1
        elif part:
            n += 1
    return n


def stack_report(elf: Path, build_dir: Path, target: Board) -> dict:
    """Worst-case stack of the control interrupt: frames from .su (or the prologue), call graph
    from the disassembly; returns figures and the worst path."""
    su: dict[str, tuple[int, str]] = {}
    for f in build_dir.rglob("*.su"):
        for line in f.read_text(errors="replace").splitlines():
            parts = line.rsplit("\t", 2)
            if len(parts) == 3:
                name = parts[0].rsplit(":", 1)[-1]
                su[name] = (int(parts[1]), parts[2])
    dis = _run([target.prefix + "objdump", "-d", "--no-show-raw-insn", str(elf)], "objdump")
    calls: dict[str, set[str]] = {}
    indirect: dict[str, bool] = {}
    prologue: dict[str, int] = {}
    cur = None
    lines_in = 0
    for line in dis.splitlines():
        m = _FUNC_RE.match(line)
        if m:
            cur = m.group(2)
            calls.setdefault(cur, set())
            prologue[cur] = 0
            lines_in = 0
            continue
        if cur is None or not line.strip():
            continue
        lines_in += 1
        c = _CALL_RE.search(line)
        if c and c.group(3) != cur and (c.group(4) is None or c.group(1) == "bl"):
            calls[cur].add(c.group(3))
        if re.search(r"\sblx\s+r\d+", line) or re.search(r"\sbx\s+r(?!14)\d+", line):
            indirect[cur] = True
        if lines_in <= 8:
            pm = _PUSH_RE.search(line)
            if pm:
                prologue[cur] += 4 * _reg_count(pm.group(2))
            vm = _VPUSH_RE.search(line)
            if vm:
                regs = vm.group(1)
                prologue[cur] += (8 if "d" in regs else 4) * _reg_count(regs.replace("d", "r").replace("s", "r"))
            sm = _SUBSP_RE.search(line)
            if sm:
                prologue[cur] += int(sm.group(1))
    for caller, callee in target.indirect:
        calls.setdefault(caller, set()).add(callee)
        indirect.pop(caller, None)

    def frame(fn: str) -> tuple[int, str]:
        if fn in su:
            return su[fn][0], "su" + ("" if su[fn][1] == "static" else f" ({su[fn][1]})")
        return prologue.get(fn, 0), "prologue"

    memo: dict[str, tuple[int, list[str]]] = {}
    unresolved: set[str] = set()
    recursion: set[str] = set()

    def worst(fn: str, stack: tuple) -> tuple[int, list[str]]:
        if fn in stack:
            recursion.add(fn)
            return 0, []
        if fn in memo:
            return memo[fn]
        if indirect.get(fn):
            unresolved.add(fn)
        best, path = 0, []
        for callee in sorted(calls.get(fn, ())):
            d, p = worst(callee, stack + (fn,))
            if d > best:
                best, path = d, p
        own = frame(fn)[0]
        memo[fn] = (own + best, [fn] + path)
        return memo[fn]

    if target.isr not in calls:
        raise BuildError(f"stack analysis: {target.isr} not found in {elf.name}")
    depth, path = worst(target.isr, ())
    return {"isr": target.isr, "call_chain": depth, "exception_frame": target.exception_frame,
            "total": depth + target.exception_frame, "frame_note": target.frame_note,
            "path": [(fn, *frame(fn)) for fn in path],
            "unresolved_indirect": sorted(unresolved), "recursion": sorted(recursion),
            "dynamic": sorted(fn for fn in memo if fn in su and su[fn][1] != "static")}


def format_stack(st: dict) -> list[str]:
    lines = [f"worst-case stack of {st['isr']}: {st['total']} B = {st['call_chain']} B call chain + "
             f"{st['exception_frame']} B exception frame ({st.get('frame_note', 'FPU context')})"]
    for fn, size, how in st["path"]:
        lines.append(f"  {size:5d} B  {fn}  [{how}]")
    if st["unresolved_indirect"]:
        lines.append("  unresolved indirect calls in: " + ", ".join(st["unresolved_indirect"]))
    if st["recursion"]:
        lines.append("  recursion through: " + ", ".join(st["recursion"]))
    return lines


# ------------------------------------------------------------------------------------ output

MANIFEST = "firmware.json"
IMAGE_EXTS = (".elf", ".bin", ".hex", ".map")   # the images build copies into DIR, of IMAGE_NAMES[port]


def _firmware_check(folder: Path) -> str | None:
    """The ownership check of a firmware DIR (``codegen.output.Owner``): the folder's
    ``.esostc-manifest.json`` lists every file with its sha256; a DIR of an esostc before the one
    output writer has instead ``firmware.json`` with a ``files`` map of the same kind."""
    if (folder / output.MANIFEST).exists() or not (folder / MANIFEST).exists():
        return output.check_manifest(folder, "firmware")
    try:
        listed = dict(json.loads((folder / MANIFEST).read_text())["files"])
    except (OSError, ValueError, KeyError, TypeError):
        return f"{folder} is not empty and holds no {output.MANIFEST} of esostc firmware output"
    for entry in sorted(folder.iterdir()):
        if entry.name == MANIFEST:
            continue
        want = listed.get(entry.name)
        if want is None or entry.is_symlink() or not entry.is_file() or output.sha256_file(entry) != want:
            return f"{entry} is not esostc firmware output (or was edited)"
    return None


def _firmware_claims(folder: Path) -> set[str]:
    """What esostc wrote into a firmware DIR, edited or not (its manifest's files, or the legacy
    ``firmware.json`` map)."""
    if (folder / output.MANIFEST).exists() or not (folder / MANIFEST).exists():
        return output.manifest_claims(folder)
    try:
        return {MANIFEST} | set(dict(json.loads((folder / MANIFEST).read_text())["files"]))
    except (OSError, ValueError, KeyError, TypeError):
        return set()


firmware_owner = output.Owner(_firmware_check, _firmware_claims)


def firmware_names(cfg: Config, board: Board, program: ExperimentProgram | None = None) -> tuple[str, ...]:
    """Every file ``build`` writes into DIR, known from the config before any work: the controller's
    (``<prefix>.h``, ``<prefix>.c``), controller_api.h, CMakeLists.txt, board_config.h, the images,
    stack_usage.txt and firmware.json (codegen.output adds its manifest)."""
    prefix = cfg.controller.prefix      # firmware_config changes the target profile, never the prefix
    base = IMAGE_NAMES[board.port]
    extra = (PROGRAM_FILE,) if program is not None else ()
    return (f"{prefix}.h", f"{prefix}.c", API_HEADER, CMAKE_LISTS, "board_config.h", *extra,
            *(f"{base}{ext}" for ext in IMAGE_EXTS), "stack_usage.txt", MANIFEST)


def check_firmware_out(out: Path, force: bool = False, names: tuple[str, ...] = ()) -> None:
    """DIR may be replaced only if it holds exactly the files of a previous run, unedited (or ``force``);
    ``names`` (``firmware_names``): with ``force``, one in the place of a file of the user's is refused
    now, not at the swap after the build."""
    output.check_dir(out, firmware_owner, force=force, option="--out", names=names)


@dataclass
class FirmwareResult:
    out: Path
    size: dict
    stack: dict
    warnings: list
    files: list


def firmware_sources(cfg: Config, board: Board, program: ExperimentProgram | None = None) -> list[GeneratedFile]:
    """``codegen.firmware.render_sources`` with the closed-loop ranges a fixed-point controller needs
    (``program``: the identification experiment it plays, ``experiment_program.c``)."""
    return render_sources(firmware_config(cfg, board), board, closed_loop_state_ranges, program)


def _no_stage(message: str) -> None:
    """The default ``stage`` callback: says nothing (the command layer prints, esostc.progress)."""


def build(cfg: Config, target_name: str, out: Path, force: bool = False,
          stage: Callable[[str], None] = _no_stage, program: ExperimentProgram | None = None) -> FirmwareResult:
    """Generate, build, measure and write the firmware of ``target_name`` into ``out``;
    ``stage(message)`` is called before each stage (once the config is known to fit the board)."""
    if target_name not in BOARDS:
        raise ConfigError("--target", f"unknown target {target_name!r}; known: {', '.join(BOARDS)}")
    target = BOARDS[target_name]
    out = Path(out)
    check_firmware_out(out, force, firmware_names(cfg, target, program))
    fw_cfg = firmware_config(cfg, target)
    check_firmware(cfg, target)   # a config the board cannot take is refused before any stage line
    if program is not None:       # and so is a program it cannot play
        knot_table(program, fw_cfg, board_values(fw_cfg, target), target)
    stage(f"generating the controller ({fw_cfg.controller.prefix}, {number_format(fw_cfg)}), controller_api.h and "
          f"board_config.h for {target.name}")
    files = firmware_sources(cfg, target, program)
    with tempfile.TemporaryDirectory(prefix="esostc-fw-") as tmp:
        tmp = Path(tmp)
        src = tmp / "src"
        src.mkdir()
        for f in files:
            (src / f.name).write_text(f.text, encoding="utf-8", newline="\n")
        stage(f"building the firmware (cmake, {target.port} port, {target.prefix}gcc)")
        elf, log = cmake_build(src, src, tmp / "build", target, target.port)
        warnings = [ln for ln in log.splitlines() if "warning:" in ln]
        stage("measuring flash, RAM and the worst-case stack of the control interrupt")
        size = size_figures(elf, target)
        stack = stack_report(elf, tmp / "build", target)
        stage(f"writing {out}")
        # the one output writer: staged beside DIR, swapped in atomically, ownership re-checked
        with output.staged_dir(out, firmware_owner, force=force, option="--out", manifest="firmware",
                               purpose="firmware") as folder:
            for f in files:
                shutil.copy2(src / f.name, folder / f.name)
            base = IMAGE_NAMES[target.port]
            for ext in IMAGE_EXTS:
                shutil.copy2(tmp / "build" / f"{base}{ext}", folder / f"{base}{ext}")
            (folder / "stack_usage.txt").write_text("\n".join(format_stack(stack)) + "\n")
            names = sorted(p.name for p in folder.iterdir())
            figures = {"generator": GENERATOR, "target": target.name, "size": size, "stack": stack}
            (folder / MANIFEST).write_text(json.dumps(figures, indent=1) + "\n")
    return FirmwareResult(out, size, stack, warnings, names + [MANIFEST])
