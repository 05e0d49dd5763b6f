"""Issue 15: the packaged binary loads on every Linux importer's machine. It is read from
fmu/TowedSystem.fmu as shipped: its ELF version requirements (glibc 2.17 at most), the
libraries it needs, its instruction set (baseline x86-64 but the SIMD dispatch's AVX2
kernels, no FMA), its size and debug sections; the external checker fmutool
(fmu-manipulation-toolbox) and fmpy's validate_fmu find the archive compliant; and it computes
the same numbers to the bit as the natively built code (here through towed-bench's C-ABI
benchmark, on this CPU and on an emulated one without AVX, and in test_fmu.py's
test_simulate_fmu_equals_the_core_library through fmpy), executing no more instructions than
the natively built code does (its vectorised kernels, counted under callgrind)."""

from __future__ import annotations

import io
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import capstone
import pytest
from conftest import REPO, _cargo_env
from elftools.elf.constants import SH_FLAGS
from elftools.elf.dynamic import DynamicSection
from elftools.elf.elffile import ELFFile
from elftools.elf.gnuversions import GNUVerNeedSection, GNUVerSymSection

BINARY = "binaries/linux64/TowedSystem.so"
# The manylinux2014 baseline: RHEL/CentOS 7's glibc.
GLIBC_MAX = (2, 17)
# glibc's own libraries, the loader, and GCC's runtime support library.
ALLOWED_NEEDED = {"libc.so.6", "libm.so.6", "libpthread.so.0", "libdl.so.2", "ld-linux-x86-64.so.2",
                  "libgcc_s.so.1"}
# The stripped library is 1.06 MB (the Cargo profile `fmu`: four codegen units): 21 kernels
# with an AVX2 and a baseline copy each, and the standard library's panic machinery (its
# backtrace symboliser alone about 0.17 MB, which a stable toolchain cannot leave out). The
# budget bounds the growth of the kernels' code, which a new dispatched function or a larger
# inlined loop doubles; the line tables (about 5 MB) and the symbol table (0.14 MB) are
# checked for directly.
SIZE_MAX = 1_179_648  # 1.125 MiB
# The data-parallel kernels run through src/model/simd.rs, each with one copy compiled for
# AVX2: the frames (frame::frames), a planar line's chords for the outputs (sim.rs's
# Lanes::chords), the old level's fields (scheme/old.rs: SecondOrder and
# Paper), the interior nodes' equations (scheme/batch.rs: planar and 3-D, SecondOrder and
# Paper, still water and a current), their reduction to the cell rows (step/newton.rs:
# planar and 3-D, SecondOrder and Paper), the reduced system's partitioned solve and its
# solution's gather into node order (solver/stair.rs), the Newton update with the checks' bounds (step/newton.rs), the
# predictor and the planar path's sweep (step/mod.rs) and the output tension's tangential
# loads (step/output.rs).
KERNELS = 22


@pytest.fixture(scope="module")
def binary(towed_fmu) -> bytes:
    with zipfile.ZipFile(towed_fmu) as z:
        assert BINARY in z.namelist(), f"{towed_fmu} has no {BINARY}: {z.namelist()}"
        return z.read(BINARY)


@pytest.fixture(scope="module")
def elf(binary) -> ELFFile:
    return ELFFile(io.BytesIO(binary))


def _version(name: str) -> tuple[int, ...]:
    return tuple(int(x) for x in name.split("_", 1)[1].split("."))


def test_it_is_an_x86_64_shared_library(elf):
    assert elf.elfclass == 64 and elf["e_machine"] == "EM_X86_64" and elf["e_type"] == "ET_DYN"


def test_no_glibc_symbol_version_above_2_17_and_no_library_outside_glibc(elf):
    needed = sorted(t.needed for s in elf.iter_sections() if isinstance(s, DynamicSection)
                    for t in s.iter_tags() if t.entry.d_tag == "DT_NEEDED")
    assert needed, "no DT_NEEDED entries: not a dynamically linked library?"
    outside = [n for n in needed if n not in ALLOWED_NEEDED]
    assert not outside, f"needs libraries outside glibc and libgcc_s: {outside}"

    verneed = next(s for s in elf.iter_sections() if isinstance(s, GNUVerNeedSection))
    versym = next(s for s in elf.iter_sections() if isinstance(s, GNUVerSymSection))
    dynsym = elf.get_section_by_name(".dynsym")
    # vna_other (the index .gnu.version uses) -> (library, version name)
    required = {aux["vna_other"]: (vn.name, aux.name)
                for vn, auxs in verneed.iter_versions() for aux in auxs}
    assert required, "no version requirements at all"
    by_version: dict[str, list[str]] = {}
    for i, sym in enumerate(dynsym.iter_symbols()):
        ndx = versym.get_symbol(i)["ndx"]
        if ndx in required:
            by_version.setdefault(required[ndx][1], []).append(sym.name)
    too_new, foreign = [], []
    for lib, name in required.values():
        if name.startswith("GLIBC_"):
            if _version(name) > GLIBC_MAX:
                too_new.append(f"{name} ({lib}): {', '.join(sorted(by_version.get(name, [])))}")
        elif not (lib == "libgcc_s.so.1" and name.startswith("GCC_")):
            foreign.append(f"{name} ({lib})")
    assert not too_new, f"symbol versions newer than GLIBC_{'.'.join(map(str, GLIBC_MAX))}: {too_new}"
    assert not foreign, f"version requirements outside glibc and libgcc_s: {foreign}"
    glibc = [n for _, n in required.values() if n.startswith("GLIBC_")]
    print(f"\nnewest glibc symbol version: {max(glibc, key=_version)}; needed: {needed}")


def test_undefined_unversioned_symbols_are_weak(elf):
    """A strong undefined symbol without a version binds to whatever the loading system's
    glibc has (or fails to load there); Rust's standard library asks for newer functions
    (statx, gettid, ...) weakly and falls back when they are missing."""
    versym = next(s for s in elf.iter_sections() if isinstance(s, GNUVerSymSection))
    strong = [sym.name for i, sym in enumerate(elf.get_section_by_name(".dynsym").iter_symbols())
              if sym.name and sym["st_shndx"] == "SHN_UNDEF" and versym.get_symbol(i)["ndx"] in ("VER_NDX_GLOBAL", 1)
              and sym["st_info"]["bind"] != "STB_WEAK"]
    assert not strong, f"strong undefined symbols without a version: {strong}"


def test_size_and_no_debug_information(elf, binary):
    names = [s.name for s in elf.iter_sections()]
    debug = [n for n in names if n.startswith((".debug", ".zdebug", ".gnu_debug"))]
    assert not debug, f"debug sections in the packaged library: {debug}"
    assert ".symtab" not in names, "the packaged library is not stripped (.symtab present)"
    assert len(binary) <= SIZE_MAX, f"{len(binary)} bytes > {SIZE_MAX}"
    # The FMI functions stay exported.
    exported = {s.name for s in elf.get_section_by_name(".dynsym").iter_symbols() if s["st_shndx"] != "SHN_UNDEF"}
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2GetReal", "fmi2FreeInstance"} <= exported


# Instruction groups of baseline x86-64 (SSE2 and older): capstone tags every instruction of a
# later extension (SSE3, SSSE3, SSE4, AVX, FMA, BMI, ...) with that extension's group.
BASELINE_GROUPS = {getattr(capstone.x86, "X86_GRP_" + g) for g in
                   ("JUMP", "CALL", "RET", "INT", "IRET", "BRANCH_RELATIVE", "PRIVILEGE", "MODE64",
                    "SSE1", "SSE2", "CMOV", "FPU", "MMX")}
# Not baseline although capstone may give them no group (cmpxchg16b is x86-64-v2).
NOT_BASELINE = {"popcnt", "lzcnt", "movbe", "cmpxchg16b", "crc32", "rdrand", "rdseed"}
# The SIMD dispatch's kernels (src/model/simd.rs) are compiled for x86-64-v3: VEX-encoded AVX
# and AVX2 instructions (capstone adds NOVLX to those that AVX-512VL would encode otherwise), and
# in the same functions whatever else that level has (BMI1/2, LZCNT, POPCNT, SSE3-4.2).
AVX = {"AVX", "AVX2"}
X86_64_V3 = AVX | {"NOVLX", "BMI", "BMI2", "SSE3", "SSSE3", "SSE41", "SSE42"}
V3_MNEMONICS = {"lzcnt", "popcnt"}
# Fused multiply-add (FMA3, FMA4): never, on any path (an FMA rounds once where the baseline
# rounds twice, so the paths would differ).
FMA = {"FMA", "FMA4"}
# The CPU-feature detection behind the dispatch (std_detect): cpuid, and xgetbv only after
# cpuid reports OSXSAVE.
DETECTION = {"cpuid", "xgetbv"}


def _functions(elf: ELFFile) -> list[tuple[int, int]]:
    """(start, end) of every function of a stripped binary, from its unwind tables (.eh_frame)."""
    from elftools.dwarf.callframe import FDE
    return sorted((e["initial_location"], e["initial_location"] + e["address_range"])
                  for e in elf.get_dwarf_info().EH_CFI_entries() if isinstance(e, FDE))


def _beyond_baseline(elf: ELFFile) -> tuple[int, list[tuple[int, str, frozenset[str]]]]:
    """(instructions decoded, [(address, text, groups beyond baseline)]) of every instruction of
    the executable sections beyond baseline x86-64 or in DETECTION. tzcnt is left out: its
    encoding is `rep bsf`, which a CPU without BMI1 executes as bsf, with the same result for
    the non-zero inputs LLVM emits it for."""
    cs = capstone.Cs(capstone.CS_ARCH_X86, capstone.CS_MODE_64)
    cs.detail = True
    names = {getattr(capstone.x86, n): n[8:] for n in dir(capstone.x86) if n.startswith("X86_GRP_")}
    found = []
    count = 0
    for sec in elf.iter_sections():
        if not sec["sh_flags"] & SH_FLAGS.SHF_EXECINSTR:
            continue
        data, addr, end = sec.data(), sec["sh_addr"], sec["sh_addr"] + sec["sh_size"]
        while addr < end:  # capstone stops at bytes it cannot decode (padding): skip them
            last = addr
            for ins in cs.disasm(data[addr - sec["sh_addr"]:], addr):
                count += 1
                last = ins.address + ins.size
                extra = frozenset(names.get(g, str(g)) for g in set(ins.groups) - BASELINE_GROUPS)
                if ins.mnemonic == "tzcnt" and ins.bytes[0] == 0xF3:
                    continue
                if extra or ins.mnemonic in NOT_BASELINE | DETECTION:
                    found.append((ins.address, f"{ins.address:#x} {ins.mnemonic} {ins.op_str}", extra))
            addr = last if last > addr else addr + 1
    return count, found


def test_baseline_x86_64_but_the_dispatched_avx2_kernels_and_no_fma(elf):
    """Baseline x86-64 code everywhere (as no target-cpu or target-feature flag would leave it)
    but in the SIMD dispatch's kernels: the functions (from the unwind tables) that hold AVX
    code, no more of them than the kernels have AVX2 copies, and x86-64-v3 instructions only
    there; never an FMA instruction. That the AVX2 code runs only behind its runtime check is
    what test_same_bits_on_an_emulated_cpu_without_avx2 shows: the emulator stops a process at
    its first AVX instruction."""
    count, found = _beyond_baseline(elf)
    assert count > 50_000, f"only {count} instructions decoded"
    def mnemonic(text: str) -> str:
        return text.split()[1]

    fma = [t for _, t, g in found if g & FMA or mnemonic(t).startswith(("vfmadd", "vfmsub", "vfnmadd", "vfnmsub"))]
    assert not fma, f"FMA instructions: {fma[:5]} ({len(fma)})"
    functions = _functions(elf)

    def function(address: int) -> tuple[int, int] | None:
        return next((f for f in functions if f[0] <= address < f[1]), None)

    kernels = {function(a) for a, _, g in found if g & AVX}
    assert kernels, "no AVX2 code: the SIMD dispatch's kernels are missing"
    assert None not in kernels, "AVX instructions outside every function of the unwind tables"
    assert len(kernels) <= KERNELS, (
        f"AVX instructions in {len(kernels)} functions, more than the {KERNELS} dispatched kernel(s): "
        + ", ".join(f"{a:#x}-{b:#x}" for a, b in sorted(kernels)))
    other: dict[str, list[str]] = {}
    for a, t, g in found:
        in_kernel = function(a) in kernels and (g or mnemonic(t) in V3_MNEMONICS) and g <= X86_64_V3
        if not in_kernel and mnemonic(t) not in DETECTION:
            other.setdefault(",".join(sorted(g)) or mnemonic(t), []).append(t)
    assert not other, "beyond baseline x86-64 outside the dispatched kernels: " + "; ".join(
        f"{k}: {v[:3]} ({len(v)})" for k, v in other.items())
    inside = sum(1 for a, _, _ in found if function(a) in kernels)
    print(f"\n{inside} x86-64-v3 instructions in {len(kernels)} function(s) of {len(functions)}; "
          f"detection: {sorted({mnemonic(t) for _, t, _ in found if mnemonic(t) in DETECTION})}")


def test_fmutool_check_finds_it_compliant(towed_fmu):
    fmutool = Path(sys.executable).with_name("fmutool")
    r = subprocess.run([str(fmutool), "-input", str(towed_fmu), "-check"], capture_output=True, text=True,
                       timeout=300)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "This FMU seems to be compliant with FMI-2.0." in out, out
    assert "No semantic error against the FMI-2 standard." in out, out
    assert not re.search(r"^\s*(ERROR|WARNING)\b", out, re.M), out


def test_description_and_documentation_name_the_platform(towed_fmu):
    """The portable archive does not call itself a native build, and its documentation says
    which platform and glibc it carries."""
    with zipfile.ZipFile(towed_fmu) as z:
        xml = z.read("modelDescription.xml").decode()
        doc = z.read("documentation/index.html").decode()
        binaries = [n for n in z.namelist() if n.startswith("binaries/") and not n.endswith("/")]
        comment = z.comment.decode()
    assert binaries == [BINARY]
    assert "NATIVE BUILD" not in xml
    assert "portable x86_64-unknown-linux-gnu.2.17" in comment, comment
    assert "<!-- PLATFORMS -->" not in doc
    assert f"<code>{BINARY}</code>, for x86-64 Linux with glibc 2.17 or newer" in doc


def test_same_results_to_the_bit_as_the_natively_linked_code(binary, tmp_path):
    """towed-bench --libraries runs the default scenario (60 s at 0.01-s and 0.1-s steps)
    through its own natively linked FMI functions and through the packaged binary loaded with
    dlopen, and fails unless the outputs agree to the bit at every step: the portable build
    (zig's linker, glibc 2.17's symbol versions) changes no floating-point result."""
    so = tmp_path / "TowedSystem.so"
    so.write_bytes(binary)
    r = subprocess.run(["cargo", "run", "--release", "-q", "--bin", "towed-bench", "--", "--libraries", "--repeats",
                        "1", str(so)], cwd=REPO, capture_output=True, text=True, env=_cargo_env(), timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Outputs bit-identical across the libraries at every step." in r.stdout, r.stdout
    assert r.stdout.count(str(so)) == 2 and r.stdout.count("linked in") == 2, r.stdout


def _self_instructions_by_object(callgrind_out: Path) -> dict[str, int]:
    """Instructions executed in each ELF object (self cost, calls into other objects not
    counted) from a callgrind output file: cost lines are summed under the object of the
    function they belong to; the line after `calls=` is a call's inclusive cost and skipped."""
    names: dict[str, str] = {}
    totals: dict[str, int] = {}
    current, after_call = "", False
    for line in callgrind_out.read_text().splitlines():
        obj = re.match(r"(c?ob)=(?:\((\d+)\))?\s*(.*)", line)
        if obj:
            kind, ident, name = obj.groups()
            if ident and name:
                names[ident] = name
            if kind == "ob":
                current = names.get(ident, name) if ident else name
        elif line.startswith("calls="):
            after_call = True
        elif line[:1].isdigit() or line[:1] in "+-*":
            if after_call:
                after_call = False
                continue
            parts = line.split()
            if len(parts) >= 2:
                totals[current] = totals.get(current, 0) + int(parts[1])
    return totals


def test_the_packaged_library_runs_the_instructions_of_the_benchmarked_code(binary, tmp_path):
    """The packaged library does the work of the code the benchmarks link in, not more: the
    node kernel and the reduction are loops over SIMD lanes that the compiler vectorises, and
    a build that does not (one codegen unit: 4× the node kernel's instructions, the library
    1.6× slower) would pass every bitwise test. Under callgrind (instruction counts, not
    time), towed-bench --libraries runs the same steps through its linked-in FMI functions and
    through the packaged binary; the binary's instructions must stay within 15 % of towed-bench's
    own (which include the benchmark's small driver)."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.fail("valgrind is missing: scripts/test.sh installs it (scripts/valgrind.sh)")
    so = tmp_path / "TowedSystem.so"
    so.write_bytes(binary)
    out = tmp_path / "callgrind.out"
    bench = _towed_bench()
    r = subprocess.run([valgrind, "--tool=callgrind", f"--callgrind-out-file={out}", bench, "--libraries",
                        "--repeats", "1", "--duration", "3", str(so)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Outputs bit-identical across the libraries at every step." in r.stdout, r.stdout
    totals = _self_instructions_by_object(out)
    packaged = sum(v for k, v in totals.items() if k.endswith("/TowedSystem.so"))
    linked = sum(v for k, v in totals.items() if k == bench or k.endswith("/towed-bench"))
    print(f"\ninstructions: packaged library {packaged:,}, towed-bench (linked-in code and driver) {linked:,}, "
          f"ratio {packaged / linked:.3f}")
    assert linked > 10_000_000 and packaged > 10_000_000, totals
    assert packaged <= 1.15 * linked, f"the packaged library ran {packaged / linked:.2f}× the linked-in code's instructions"


# qemu's generic x86-64 CPU without SSE3: baseline x86-64 (SSE2) and nothing later, so no AVX.
BASELINE_CPU = "qemu64,-sse3"


def _qemu() -> str:
    """Debian's user-mode emulator of x86-64 (qemu-user-static), installed with apt-get when
    missing (as root, as CI runs); skips only where Debian's package cannot exist."""
    for name in ("qemu-x86_64-static", "qemu-x86_64"):
        if exe := shutil.which(name):
            return exe
    if shutil.which("apt-get") is None:
        pytest.skip("no apt-get here: Debian's qemu-user-static cannot be installed")
    if os.geteuid() != 0:
        pytest.fail("qemu-user-static is missing: install it (`apt-get install qemu-user-static`, as root)")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    install = ["apt-get", "install", "-y", "-qq", "--no-install-recommends", "qemu-user-static"]
    if subprocess.run(install, env=env, capture_output=True).returncode != 0:
        subprocess.run(["apt-get", "update", "-qq"], env=env, check=True, capture_output=True)
        subprocess.run(install, env=env, check=True, capture_output=True)
    exe = shutil.which("qemu-x86_64-static")
    assert exe, "apt-get installed qemu-user-static without qemu-x86_64-static"
    return exe


def _towed_bench() -> str:
    """The natively built towed-bench (its path from cargo, wherever the target folder is)."""
    r = subprocess.run(["cargo", "build", "--release", "-q", "--bin", "towed-bench", "--message-format=json"],
                       cwd=REPO, capture_output=True, text=True, env=_cargo_env(), timeout=900)
    assert r.returncode == 0, r.stderr
    for line in r.stdout.splitlines():
        msg = json.loads(line)
        if msg.get("reason") == "compiler-artifact" and msg["target"]["name"] == "towed-bench" and msg["executable"]:
            return msg["executable"]
    raise AssertionError(f"cargo named no towed-bench executable: {r.stdout[-2000:]}")


def _host_has_avx2() -> bool:
    flags = next((ln for ln in Path("/proc/cpuinfo").read_text().splitlines() if ln.startswith("flags")), "")
    return {"avx2", "fma"} <= set(flags.split())


def test_same_bits_on_an_emulated_cpu_without_avx2(binary, tmp_path):
    """The packaged library runs on a CPU with baseline x86-64 only and computes the same bits
    as on this one: towed-bench --libraries drives it (and its own linked-in copy) through the
    C ABI, natively (the AVX2 path where this CPU has it) and under qemu-user emulating a CPU
    without SSE3 or AVX (where the first AVX instruction would stop the process with SIGILL),
    and the digests of every output at every step (30 s of the default scenario at 0.01-s and
    0.1-s steps) agree."""
    if platform.machine() != "x86_64":
        pytest.skip(f"the packaged x86-64 library and its driver run natively on x86-64 only ({platform.machine()})")
    qemu = _qemu()
    so = tmp_path / "TowedSystem.so"
    so.write_bytes(binary)
    args = [_towed_bench(), "--libraries", "--repeats", "1", "--duration", "30", str(so)]
    runs = {}
    for where, cmd in (("native", args), ("emulated", [qemu, "-cpu", BASELINE_CPU, *args])):
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"{where}: {r.returncode}\n{r.stdout}{r.stderr}"
        assert "Outputs bit-identical across the libraries at every step." in r.stdout, r.stdout
        path = re.search(r"^SIMD path of this CPU: (\w+)$", r.stdout, re.M)
        digests = re.findall(r"outputs digest ([0-9a-f]{16}) \((\d+) values\)", r.stdout)
        assert path and len(digests) == 2, r.stdout
        runs[where] = (path.group(1), digests)
        print(f"\n{where}: {path.group(1)} path, digests {digests}")
    assert runs["emulated"][0] == "Baseline", runs
    if _host_has_avx2():
        assert runs["native"][0] == "Avx2", runs
    else:
        print("this CPU has no AVX2: both runs take the baseline path")
    assert runs["native"][1] == runs["emulated"][1], runs


def test_a_build_that_cannot_install_the_portable_toolchain_fails_loudly(tmp_path):
    """No silent native fallback: a copy of the sources built where the toolchain cannot be
    installed (here: no Python interpreter at the given path, an empty toolchain folder) fails
    with a message that says what to install or set, and leaves no archive (an earlier one is
    deleted)."""
    copy = tmp_path / "repo"
    copy.mkdir()
    for name in ("Cargo.lock", "build.rs"):
        shutil.copy2(REPO / name, copy / name)
    # Another package name, so that the copy's build script has units of its own in the shared
    # target folder (the root package's do not depend on its path) and leaves ours alone.
    manifest = (REPO / "Cargo.toml").read_text()
    assert manifest.startswith('[package]\nname = "towed_system"\n'), manifest[:60]
    (copy / "Cargo.toml").write_text(manifest.replace('name = "towed_system"', 'name = "towed_system_probe"', 1))
    for name in ("src", "modelDescription"):
        shutil.copytree(REPO / name, copy / name)
    (copy / "fmu").mkdir()
    (copy / "fmu" / "TowedSystem.fmu").write_bytes(b"an archive of an earlier build")
    env = _cargo_env()
    env.pop("TOWED_SYSTEM_NATIVE_FMU", None)
    # The shared target folder lets the copy reuse the compiled build dependencies.
    env.setdefault("CARGO_TARGET_DIR", str(REPO / "target"))
    env.update(TOWED_SYSTEM_TOOLCHAIN_DIR=str(tmp_path / "tools"), TOWED_SYSTEM_PYTHON=str(tmp_path / "no-python"))
    r = subprocess.run(["cargo", "check", "--release", "--lib", "--offline"], cwd=copy, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode != 0, r.stderr
    assert "cannot install the portable FMU toolchain (ziglang==" in r.stderr, r.stderr
    assert "apt-get install python3-venv" in r.stderr and "TOWED_SYSTEM_NATIVE_FMU=1" in r.stderr, r.stderr
    assert not (copy / "fmu" / "TowedSystem.fmu").exists()
