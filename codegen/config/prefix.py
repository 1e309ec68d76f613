"""The C names a controller prefix gives, and the rules that refuse one.

A prefix names the generated files and every symbol in them: it must be a C identifier that is
no C or C++ keyword, gives no name the C library or POSIX reserves, and names no header or
source it would shadow. Each rule raises ``ConfigError(field, reason)`` naming the rule.
"""
from __future__ import annotations

import functools
import re
from typing import Any

from ..errors import ConfigError, shown

C_KEYWORDS = frozenset(
    """auto break case char const continue default do double else enum extern float for goto if
    inline int long register restrict return short signed sizeof static struct switch typedef union
    unsigned void volatile while _Alignas _Alignof _Atomic _Bool _Complex _Generic _Imaginary _Noreturn
    _Static_assert _Thread_local""".split()
)
# C++'s keywords that C lacks: the generated header is also included from C++ (extern "C")
CPP_KEYWORDS = frozenset(
    """alignas alignof and and_eq asm bitand bitor bool catch char8_t char16_t char32_t class compl concept
    consteval constexpr constinit const_cast co_await co_return co_yield decltype delete dynamic_cast explicit
    export false friend mutable namespace new noexcept not not_eq nullptr operator or or_eq private protected
    public reinterpret_cast requires static_assert static_cast template this thread_local throw true try typeid
    typename using virtual wchar_t xor xor_eq""".split()
)
PREFIX_MAX_LEN = 24  # keeps every emitted identifier within C99's 31 significant characters
# File names the generated <prefix>.h and <prefix>.c must not take: they would shadow a header on the
# include path (compared ignoring case, as on case-insensitive file systems) or replace a source
# compiled beside them: every header of C99 and C11, the test framework, the sources of firmware/ and
# host_sim/csrc (tests/commands/test_attacks.py checks that this list covers those folders) and the firmware's
# generated controller_api.h.
C_STD_HEADERS = frozenset(
    """assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal stdarg stdbool
    stddef stdint stdio stdlib string tgmath time wchar wctype stdalign stdatomic stdnoreturn threads uchar
    cmocka""".split()
)
PROJECT_FILE_NAMES = frozenset(
    """board_config control_task controller cortex_m_core fw_float hal hal_cortex_m hal_host hal_pil main
    main_pil pil_protocol pil_stm32f405 pil_stm32g071 plausibility sensor startup_cortex_m startup_stm32f405
    startup_stm32g071 stm32f405_core stm32f405_regs stm32g071_core stm32g071_regs hal_stm32f405 hal_stm32g071
    trajectory valve closed_loop fw_loop pma_plant open_loop controller_api experiment experiment_program
    telemetry hal_eva main_eva eva_harness""".split()
)


_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")

# Names the C library reserves, as regular expressions matched at the start of each name a prefix gives
# (``prefix_names``): the prefix as written followed by "_" and a lowercase word (functions, types; the
# state type ends in "_t"), and the prefix in upper case followed by "_" and an uppercase word (macros,
# the include guard).  C11 7.1.3 and 7.31 (future library directions) and POSIX.1-2017 2.2.2 (the name
# space); the rule is named in the message.  (C11 7.31.3's E + digit or uppercase letter is applied to
# the prefix as written, not to its macros: every prefix starting with "e", esostc's own among them,
# would fall under it in upper case.)
_C11 = "C11 7.31 (future library directions)"
_POSIX = "POSIX.1 2.2.2 (reserved name space)"
_RESERVED_RULES: tuple[tuple[str, str, str], ...] = (
    # (which names: "id" as written | "macro" upper case | "both", pattern, the rule)
    ("id", r"(is|to)[a-z]", f"{_C11}, <ctype.h> and <wctype.h>: is or to + a lowercase letter"),
    ("id", r"(str|mem|wcs)[a-z]",
     f"{_C11}, <stdlib.h>, <string.h> and <wchar.h>: str, mem or wcs + a lowercase letter"),
    ("id", r"E[0-9A-Z]", f"{_C11}, <errno.h>: E + a digit or an uppercase letter"),
    ("id", r"u?int[A-Za-z0-9_]*_t\Z", f"{_C11}, <stdint.h>: int or uint ... _t (type names)"),
    ("macro", r"U?INT[A-Z0-9_]*_(MAX|MIN|C)\Z", f"{_C11}, <stdint.h>: INT or UINT ... _MAX, _MIN or _C (macros)"),
    ("macro", r"SIG_?[A-Z]", f"{_C11}, <signal.h>: SIG or SIG_ + an uppercase letter (macros)"),
    ("macro", r"LC_[A-Z]", f"{_C11}, <locale.h>: LC_ + an uppercase letter (macros)"),
    ("macro", r"(PRI|SCN)[a-zX]", f"{_C11}, <inttypes.h>: PRI or SCN + a lowercase letter or X (macros)"),
    ("macro", r"FE_[A-Z]", f"{_C11}, <fenv.h>: FE_ + an uppercase letter (macros)"),
    ("macro", r"FP_[A-Z]", "C11 7.12, <math.h>: FP_ + an uppercase letter (macros)"),
    ("macro", r"TIME_[A-Z]", "C23 7.33, <time.h>: TIME_ + an uppercase letter (macros)"),
    ("id", r"(atomic|memory_order)_[a-z]", f"{_C11}, <stdatomic.h>: atomic_ or memory_order_ + a lowercase letter"),
    ("macro", r"ATOMIC_[A-Z]", f"{_C11}, <stdatomic.h>: ATOMIC_ + an uppercase letter (macros)"),
    ("id", r"(cnd|mtx|thrd|tss)_[a-z]", f"{_C11}, <threads.h>: cnd_, mtx_, thrd_ or tss_ + a lowercase letter"),
    ("both", r"(pthread|PTHREAD)_", f"{_POSIX}, <pthread.h>: pthread_, PTHREAD_"),
    ("both", r"(sem|SEM)_", f"{_POSIX}, <semaphore.h>: sem_, SEM_"),
    ("both", r"(sched|SCHED)_", f"{_POSIX}, <sched.h>: sched_, SCHED_"),
    ("both", r"(mq|MQ)_", f"{_POSIX}, <mqueue.h>: mq_, MQ_"),
    ("both", r"(aio|lio|AIO|LIO)_", f"{_POSIX}, <aio.h>: aio_, lio_, AIO_, LIO_"),
    ("both", r"(posix|POSIX)_", f"{_POSIX}: posix_, POSIX_ (reserved for POSIX itself)"),
    ("id", r"(sa|si|sigev|sival|sv|ss|uc)_", f"{_POSIX}, <signal.h>: sa_, si_, sigev_, sival_, sv_, ss_, uc_"),
    ("macro", r"(SA|SI|SIGEV|SS|BUS|CLD|FPE|ILL|POLL|SEGV|TRAP)_",
     f"{_POSIX}, <signal.h>: SA_, SI_, SIGEV_, SS_, BUS_, CLD_, FPE_, ILL_, POLL_, SEGV_, TRAP_ (macros)"),
    ("both", r"(clock|timer|tm|it|tv|CLOCK|TIMER)_",
     f"{_POSIX}, <time.h>: clock_, timer_, tm_, it_, tv_, CLOCK_, TIMER_"),
    ("both", r"(st|S|ST)_", f"{_POSIX}, <sys/stat.h> and <sys/statvfs.h>: st_, S_, ST_"),
    ("both", r"(fd|fds|FD)_", f"{_POSIX}, <sys/select.h>: fd_, fds_, FD_"),
    ("both", r"(l|F|O)_", f"{_POSIX}, <fcntl.h>: l_, F_, O_"),
    ("id", r"d_", f"{_POSIX}, <dirent.h>: d_"),
    ("both", r"(shm|MAP|MCL|MS|PROT)_", f"{_POSIX}, <sys/mman.h>: shm_, MAP_, MCL_, MS_, PROT_"),
    ("both", r"(re|rm|REG)_", f"{_POSIX}, <regex.h>: re_, rm_, REG_"),
    ("both", r"(in|inet|ip|sin|IN|INADDR|IP|IPPROTO)_",
     f"{_POSIX}, <netinet/in.h> and <arpa/inet.h>: in_, inet_, ip_, sin_, IN_, INADDR_, IP_, IPPROTO_"),
    ("both", r"(msg|cmsg|AF|PF|SO|MSG|SCM|SHUT)_", f"{_POSIX}, <sys/socket.h>: msg_, cmsg_, AF_, PF_, SO_, MSG_, "
                                                 "SCM_, SHUT_"),
    ("both", r"(ipc|IPC)_", f"{_POSIX}, <sys/ipc.h>: ipc_, IPC_"),
    ("both", r"(rlim|ru|PRIO|RLIMIT|RUSAGE)_", f"{_POSIX}, <sys/resource.h>: rlim_, ru_, PRIO_, RLIMIT_, RUSAGE_"),
)
_RESERVED = tuple((where, re.compile(pattern), rule) for where, pattern, rule in _RESERVED_RULES)


def prefix_names(prefix: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(functions and types, macros) of the kinds the generated files declare for ``prefix``."""
    upper = prefix.upper()
    return ((f"{prefix}_init", f"{prefix}_step", f"{prefix}_state_t", f"{prefix}_state_is_finite"),
            (f"{upper}_H", f"{upper}_U_MIN", f"{upper}_U_MAX", f"{upper}_SAMPLE_TIME_S", f"{upper}_NUMBER_FORMAT",
             f"{upper}_NUMBER_FORMAT_FLOAT32", f"{upper}_NUMBER_FORMAT_FIXED", f"{upper}_GENERATOR_VERSION",
             f"{upper}_CONFIG_HASH", f"{upper}_U_MIN_RAW", f"{upper}_U_MAX_RAW", f"{upper}_SAMPLE_TIME_NS"))


@functools.lru_cache(maxsize=256)   # every sampled plant of [uncertainty] validates the same three prefixes
def reserved_by(prefix: str) -> tuple[str, str] | None:
    """(a generated name, the rule that reserves it), or None when no name ``prefix`` gives is reserved."""
    if prefix.endswith("_t"):
        return prefix, f"{_POSIX}: names ending in _t (any header)"
    ids, macros = prefix_names(prefix)
    for where, pattern, rule in _RESERVED:
        for name in (ids if where == "id" else macros if where == "macro" else ids + macros):
            if pattern.match(name):
                return name, rule
    return None


def validate_prefix(name: str, prefix: str) -> None:
    """A prefix must be a plain C identifier that cannot collide with keywords or reserved names."""
    if not _IDENT.match(prefix):
        raise ConfigError(name, f"{shown(prefix)} is not a C identifier (letters, digits, '_', starting with a letter)")
    if prefix in C_KEYWORDS:
        raise ConfigError(name, f"{prefix!r} is a C keyword")
    if prefix in CPP_KEYWORDS:
        raise ConfigError(name, f"{prefix!r} is a C++ keyword (the generated header is also included from C++)")
    if len(prefix) > PREFIX_MAX_LEN:
        raise ConfigError(name, f"{shown(prefix)} is longer than {PREFIX_MAX_LEN} characters")
    if prefix.endswith("_"):
        raise ConfigError(name, f"{prefix!r} must not end with '_' (one is added)")
    if prefix.lower() in C_STD_HEADERS:
        raise ConfigError(name, f"{prefix!r} would name {prefix}.h after the standard header <{prefix.lower()}.h> "
                                "and shadow it")
    if prefix.lower() in PROJECT_FILE_NAMES:
        raise ConfigError(name, f"{prefix!r} would name {prefix}.h and {prefix}.c after a source of the firmware "
                                "or the host simulation built beside them")
    reserved = reserved_by(prefix)
    if reserved is not None:
        ident, rule = reserved
        what = "is a name" if ident == prefix else f"gives {ident}, a name"
        raise ConfigError(name, f"{prefix!r} {what} the C library reserves: {rule}")


def validate_prefixes(cfg: Any) -> None:
    """The three prefixes go into one folder (``--controller all``) and one build: no two may give
    the same file, include guard (upper case) or cmocka test file (``<prefix>_test.c``)."""
    named = (("controller.prefix", cfg.controller.prefix), ("stc.prefix", cfg.stc.prefix),
             ("pid.prefix", cfg.pid.prefix))
    for i, (name, prefix) in enumerate(named):
        for other, earlier in named[:i]:
            if prefix == earlier:
                raise ConfigError(name, f"{prefix!r} is also {other}: each controller needs its own prefix "
                                        "(their files share one folder)")
            if prefix.upper() == earlier.upper():
                raise ConfigError(name, f"{prefix!r} and {other} {earlier!r} differ only in case: their include "
                                        f"guards {prefix.upper()}_H collide (and their files, on a "
                                        "case-insensitive file system)")
            for a, b in ((prefix, earlier), (earlier, prefix)):
                if a.upper() == f"{b.upper()}_TEST":
                    raise ConfigError(name, f"{a!r} is {b!r} + '_test': the name of the cmocka test file "
                                            f"{b}_test.c (--tests) of the other controller")

