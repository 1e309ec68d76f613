"""The one output writer of esostc: folders and single files, replaced atomically, and only when ours.

Every command that writes (``generate``, ``firmware``, ``reproduce``, ``design --out``,
``simulate --csv/--plot``, ``pil --samples``, ``robust --out``, ``verify --keep``) goes through
this package. Pure Python, standard library only; it knows nothing of the generator (what a
folder's files are is the ``Owner`` its caller passes) and imports of esostc only the error class
it raises (``codegen.errors.OutputError``) and the version it stamps markers and manifests with.
Modules: ``guard`` (the checks before any work and before the swap), ``stage`` (stage containers,
``recover``), ``write`` (the transaction), ``manifest``, ``fs`` (renameat2, fsync, inode flags).

Staging
    A run builds its output in a *stage container* beside the target: a hidden sibling folder
    ``.<name>.esostc-stage-<8 hex>`` made by one ``mkdir`` with mode ``01700`` (sticky, owner
    only) that holds our marker file ``.esostc-stage`` (JSON: target name, pid, process start
    time, host, purpose) and, under the target's name, the new folder or file. The container is
    what a later run recognises as ours -- by the marker (or, for a container interrupted before
    its marker was written, by that mode and being empty), never by its name alone: a user folder
    named like ours is never touched.

Folder swap (``staged_dir``, ``write_dir``)
    1. Before any work: ``check_dir`` refuses a symlinked target, a target that is not a folder,
       a folder that is not ours (the ``owner`` check: provenance hash of every generated C file,
       or ``.esostc-manifest.json`` with the sha256 of every file) unless ``force``, and a parent
       that is not writable. The refusal says what ``force`` would do (which of esostc's files
       it replaces, which entries it keeps).
    2. Leftovers of interrupted runs for this target are recovered and removed (``recover``).
    3. The new folder is written in the container, a manifest added, every file fsync'ed.
    4. Just before the swap the ownership check is repeated on the target, and the old folder
       must be deletable (every folder in it writable), so a refusal still leaves it untouched.
    5. ``renameat2(RENAME_EXCHANGE)`` swaps the new folder and the target in one step: at every
       instant the target holds the complete old or the complete new output.
    6. The exchanged-out old folder (now inside our container) is checked again: if it changed
       meanwhile (a file added, an edit), the exchange is undone and the run refuses.
    7. The container with the old folder is deleted. If that fails (say, an immutable file),
       the new output stays and a warning names the leftover, which the next run removes.

    What esostc did not write is never lost: just before the swap (step 5) every entry of the
    old folder that its ``Owner`` does not claim -- the user's files and subfolders, the config --
    and every file this process reads (``reading``: the config) or logs to (stdout / stderr) is
    hard-linked into the new folder (the same files, not copies; folders made anew with their
    content linked), so the swap still changes the target in one step. ``force`` therefore
    replaces esostc's own files, edited or not, and keeps all else; a new file that would take
    the name of such an entry is refused. What changed in a kept entry between linking and the
    swap is linked over afterwards (``_catch_up``).

    Fallback where ``renameat2`` is missing or the filesystem refuses the exchange (ENOSYS,
    EINVAL, ENOTSUP): the old folder is renamed into the container (``.esostc-old``) and the new
    one renamed to the target -- both inside our marked container, so a run killed between the
    two renames leaves the target missing for a moment only: ``recover`` (the next run, of any
    command writing that target) renames the old folder back before it does anything else.

Single file (``staged_file``, ``write_file``)
    Written into a stage container beside it, fsync'ed, then installed with ``os.link`` (fails
    if the file appeared meanwhile: never clobbers) or, with ``force``, ``os.replace`` (atomic).
    An existing file is refused without ``force``; a file the run reads (``protect``: same inode; a
    path is the config file, a ``(role, path)`` pair says what else it is) is refused even with
    ``force``; a symlink or folder always.

Kill safety is tested by ``tests/commands/test_output.py``: the process is SIGKILLed before every file
system step of a run (an audit hook; the exchange raises the audit event
``esostc.output.exchange``) and the target must hold the old or the new output byte for byte.
"""
from .fs import RENAME_EXCHANGE as RENAME_EXCHANGE
from .fs import RENAME_NOREPLACE as RENAME_NOREPLACE
from .guard import Owner as Owner
from .guard import check_dir as check_dir
from .guard import check_file as check_file
from .guard import reading as reading
from .manifest import MANIFEST as MANIFEST
from .manifest import MANIFEST_FORMAT as MANIFEST_FORMAT
from .manifest import check_manifest as check_manifest
from .manifest import manifest_claims as manifest_claims
from .manifest import manifest_owner as manifest_owner
from .manifest import sha256_file as sha256_file
from .manifest import write_manifest as write_manifest
from .stage import MARKER as MARKER
from .stage import PROBE as PROBE
from .stage import probe as probe
from .stage import recover as recover
from .write import staged_dir as staged_dir
from .write import staged_file as staged_file
from .write import write_dir as write_dir
from .write import write_file as write_file
