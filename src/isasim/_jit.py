"""One switch between compiled (numba) and plain-Python execution.

Set the environment variable ``ISASIM_NO_JIT=1`` before importing isasim to run
every kernel as ordinary Python (slow, but debuggable with pdb and prints); numba's own
``NUMBA_DISABLE_JIT=1`` does the same.

Speed notes for the compiled functions (measured, issue 12; docs/MODEL.md section 10)
--------------------------------------------------------------------------------------
* ``error_model="numpy"``: a float division by zero gives inf or nan as in numpy instead
  of raising ZeroDivisionError.  With Python's error model every division is a possible
  exception, and a function that may raise keeps all the reference counts numba takes
  on its arrays: this alone took a quarter (conventional) to a third (hybrid) of the
  loop's time.
* Read a parameter record's fields before a function's first branch ("fields first"
  in the components).  numba takes a reference (an atomic increment) on each of a
  record's arrays when a function receives it and releases them after the record's last
  use; it drops the pair only when that use is in the function's first block.  A field
  read after an ``if`` costs about 70 ns a call for a record such as EngineParams.
  Likewise a call that is not inlined between an array's first and last use keeps the
  pair: :func:`isasim.interp.interp2` is inlined (``inline="always"``) for that reason.

Compile-time notes (issue 12; docs/MODEL.md section 10)
-------------------------------------------------------
An empty numba cache costs about 0.1-0.2 s per compiled function besides its typing and
lowering; the loop calls about 80 of them.  Two wrappers numba builds for each were pure cost:

* ``no_cfunc_wrapper=True``: the C-callable wrapper.  isasim never takes a function's C
  address (strategies are bound into the loop as globals, not passed as first-class
  functions).  Both powertrains on an empty cache: 21.3 -> 16.9 s.
* The CPython wrapper (and the machine code it calls): a component is called by compiled
  code, and from Python only by tests, maps and one-off set-up.  :func:`jit` therefore
  returns a :class:`Compiled`, whose ``inner`` dispatcher (``no_cpython_wrapper=True``) is
  what compiled callers link (numba caches it as ``<name>__cc``); a call from Python goes to
  a second dispatcher of the same function, built on the first such call and cached as
  ``<name>__py``.  16.9 -> 11.4 s.  Neither uses the function's own name: numba's cache
  index does not record the wrappers, and the own name's files hold, depending on the
  isasim that wrote them, machine code with a CPython wrapper (before 919a66b) or without
  one (919a66b to 4ba69ab); a dispatcher with a wrapper that loads code without one crashes
  (SIGSEGV) at its first Python call.
  One-off calls from Python use :func:`plain` (the Python function) instead of compiling
  that copy.  Entry points that Python calls, the kernels, are plain dispatchers
  (``jit(..., entry=True)``).
* Measured and rejected: ``inline="always"`` for every function (198 s: inlined calls nest
  and are retyped at every site), for the 52 leaf functions only (no gain),
  ``register_jitable`` instead of dispatchers (25 s), and not caching the components on
  disk (0.3 s).
* A literal argument is a type of its own to numba: a call with ``True`` and another with
  ``False``, or an index that starts as the literal ``0``, compile a function (and what it
  calls) twice.  Pass ``np.bool_(...)`` / ``np.int64(0)`` where the value is a constant;
  tests/test_default_kernel.py fails when any isasim function holds two signatures after
  the forward loop's cold compile.
* Beyond this module (2026-12-20, fourth part): the two default strategies share one loop
  (:mod:`isasim.strategies.default`), and a run that compiles it on an empty cache has a second
  process compile the loop's callees from the last while this one goes from the first
  (:func:`isasim.simulation.kernel.loop_calls`).  Both powertrains, alternating with the
  previous main: 12.8-14.2 -> 6.8-7.1 s (5.6-5.9 s in a faster minute; docs/MODEL.md section 10);
  the loop's state records as one function (``kernel.record_states``): 6.5-7.6 -> 5.9-6.4 s.
* numba's typing of operators on plain numbers is memoized (:mod:`isasim._typing_memo`, off with
  ``ISASIM_TYPING_MEMO=0``): the loop and its callees type about 3,800 such operations, 46
  distinct ones, at about 0.25 ms each.  Both powertrains on an empty cache, alternating with the
  previous main, 4 pairs (2026-12-23): 7.30-7.75 -> 6.70-7.48 s, fuel bit for bit.
* The forward and quasi-static loops skip numba's function passes (``jit(...,
  function_passes=False)``, :func:`_skip_function_passes`): the module pipeline repeats them.  0.6-1.0 s
  of the loop's own compile, which no second process shares; both powertrains on an empty cache,
  2 cores, alternating with the previous main, 10 pairs: a mean 0.41 s less (median 8.79 -> 8.40 s
  in a slow hour), loops as fast, fuel bit for bit.

Loading (issue 12, ninth part): :func:`load` reads a kernel from numba's disk cache without numba's
whole start-up, only the symbols its machine code calls (:func:`_lazy_registries`): both kernels in a
fresh process 0.35-0.40 -> 0.07-0.08 s; ``ISASIM_EAGER_REGISTRIES=1`` keeps numba's way.
"""
import contextlib
import functools
import hashlib
import itertools
import os
import pickle
import threading
import weakref
from pathlib import Path

#: Per thread: how deep inside :func:`plain` calls this thread is (compiled functions then run as Python).
_PLAIN = threading.local()

def _set(name) -> bool:
    return os.environ.get(name, "0") not in ("", "0", "false", "False")


#: The package's files (globs under its folder) that compiled code is made of: every file with a
#: compiled function, and the modules whose constants compiled functions read (numba freezes a
#: global's value into the machine code).  tests/test_cache_stamp.py fails when a file with a
#: compiled function is left out.
COMPILED_SOURCES = ("components/*.py", "strategies/*.py", "optimal/*.py", "simulation/kernel.py",
                    "simulation/qs_kernel.py", "simulation/bench.py", "simulation/books.py",
                    "simulation/schedule.py", "simulation/plant.py", "interp.py", "units.py", "_jit.py",
                    "_typing_memo.py")


@contextlib.contextmanager
def locked(path):
    """An exclusive lock (POSIX ``flock``) on the file ``path`` (created empty if missing), against
    other processes and other open files of this one; no lock where there is none to take (``path``
    None, no ``fcntl``, a folder that cannot hold the file, a file system that refuses ``flock``:
    Lustre without ``-o flock``, some NFS and CIFS mounts), and the block runs as it would alone."""
    fh = None
    try:
        import fcntl
        if path is not None:
            try:
                fh = open(path, "a")
            except PermissionError:                  # another user's lock file (a shared cache folder)
                fh = open(path, "r")
            fcntl.flock(fh, fcntl.LOCK_EX)
    except (ImportError, OSError):
        if fh is not None:
            fh.close()
        fh = None
    try:
        yield
    finally:
        if fh is not None:
            fh.close()                               # (which releases the lock)


#: The package's folder (resolved), and the digest of its compiled sources once computed.
PACKAGE_ROOT = Path(__file__).resolve().parent
_SOURCES = []


def sources_digest() -> str:
    """A digest of the names and bytes of the package's :data:`COMPILED_SOURCES`, computed once a
    process (about 2 ms): the stamp in numba's disk cache of every function that may hold isasim's
    code carries it (:func:`_stamp_with_sources`), and so do the kernels' names
    (:func:`isasim.simulation.kernel.kernel_for`)."""
    if not _SOURCES:
        h = hashlib.sha1()
        for pattern in COMPILED_SOURCES:
            for path in sorted(PACKAGE_ROOT.glob(pattern)):
                h.update(path.relative_to(PACKAGE_ROOT).as_posix().encode() + b"\0" + path.read_bytes())
        _SOURCES.append(h.hexdigest()[:16])
    return _SOURCES[0]


#: Plain Python everywhere: ``ISASIM_NO_JIT=1``, or numba's own switch ``NUMBA_DISABLE_JIT=1`` (under
#: which numba's decorators return the Python functions, which have no dispatcher to load).
NO_JIT = _set("ISASIM_NO_JIT") or _set("NUMBA_DISABLE_JIT")

if NO_JIT:
    def jit(func=None, **_kwargs):
        """Identity decorator used when ISASIM_NO_JIT is set."""
        if func is None:
            return lambda f: f
        return func
else:
    import types

    import numba
    from numba.core import types as nb_types
    from numba.extending import typeof_impl

    def _wrap_once(owner, name, wrapper_of):
        """Put ``wrapper_of(original)`` in place of ``owner.name`` (a numba method), once a process (the
        wrapper is marked ``isasim_wrapped``)."""
        original = getattr(owner, name)
        if getattr(original, "isasim_wrapped", False):
            return
        wrapped = wrapper_of(original)
        wrapped.isasim_wrapped = True
        setattr(owner, name, wrapped)

    #: The file, in each numba cache folder, that :func:`_whole_cache_writes` locks while it writes.
    CACHE_LOCK_NAME = ".isasim-cache-write.lock"

    def _cache_folder_locked(cache_file):
        """:func:`locked` on the cache folder of ``cache_file`` (numba's ``IndexDataCacheFile``): its
        :data:`CACHE_LOCK_NAME` file; no lock for a stand-in without ``_cache_path``."""
        folder = getattr(cache_file, "_cache_path", None)
        return locked(os.path.join(folder, CACHE_LOCK_NAME) if folder else None)

    def _names_on_disk(cache_file) -> set:
        """The data-file names the index on disk names, whatever source it was written for (numba's
        ``_load_index`` returns nothing for a stale one)."""
        try:
            with open(cache_file._index_path, "rb") as fh:
                if pickle.load(fh) != cache_file._version:
                    return set()
                _stamp, overloads = pickle.loads(fh.read())
            return set(overloads.values())
        except Exception:                            # noqa: BLE001 - absent, or unreadable: numba's own view
            return set()

    def _whole_cache_writes():
        """numba's write of a cache entry (``IndexDataCacheFile.save``), made whole.

        * A critical section (:func:`isasim.interrupts.critical`): the command line's Ctrl-C exit,
          and the end of a compiling helper process (SIGTERM, :func:`isasim.interrupts.end_quietly_on`),
          wait for its end.  numba writes the index (signature -> data file) and then the data file: a
          process ended between the two left an index naming a data file not yet written, or a stale
          one of the function's previous source (numba numbers a new source's files from 1 again),
          whose old machine code the next process loaded.
        * The data file first, then the index that names it, so that a reader never finds an entry
          before its machine code; and a new entry's data file is one that neither the index nor a
          stale index on disk names (numba numbers a new source's files from 1 again: written
          first, the file would have replaced machine code that a process still running the old
          source could read by the old index).
        * Under a lock of the cache folder (:func:`_cache_folder_locked`): two processes writing
          different signatures of one function at once both read the index, both took the first free
          number, and the one that wrote the index last could name the other's machine code for its
          signature.

        The entry is numba's own (index, contents); only a data file's number may differ from numba's."""
        from numba.core.caching import IndexDataCacheFile
        from . import interrupts
        if not all(hasattr(IndexDataCacheFile, m) for m in ("_load_index", "_data_name", "_save_index", "_save_data")):
            return                                   # numba's internals changed: its own writes

        def wrapper_of(_numbas_save):
            def whole(self, key, data):
                # the lock first: a Ctrl-C while another process holds it ends this one at once
                with _cache_folder_locked(self), interrupts.critical():
                    overloads = self._load_index()
                    name = overloads.get(key)
                    if name is None:
                        taken = set(overloads.values()) | _names_on_disk(self)
                        name = next(n for n in map(self._data_name, itertools.count(1)) if n not in taken)
                    self._save_data(name, data)
                    if overloads.get(key) != name:
                        overloads[key] = name
                        self._save_index(overloads)
            return whole

        _wrap_once(IndexDataCacheFile, "save", wrapper_of)

    def _uses_isasim(py_func) -> bool:
        """Whether a function is isasim's or its module holds anything of isasim's (a module, a
        function, a class): its compiled code may then hold isasim's."""
        if (getattr(py_func, "__module__", None) or "").split(".")[0] == "isasim":
            return True
        for value in list(getattr(py_func, "__globals__", {}).values()):
            try:
                name = value.__name__ if isinstance(value, types.ModuleType) else getattr(value, "__module__", None)
            except Exception:                        # noqa: BLE001 - an object that refuses: not isasim's
                continue
            if isinstance(name, str) and (name == "isasim" or name.startswith("isasim.")):
                return True
        return False

    def _stamp_with_sources():
        """Let numba's disk cache of a function that may hold isasim's code go stale with any of the
        package's compiled sources, not only with the function's own file (or cell).

        numba stamps a cached function with a hash of its own source file, and a compiled
        function holds the code of the functions it calls: ``battery.open_circuit_voltage``,
        read from the cache after an edit of ``interp.interp1``, ran the old interpolation, and
        so did every function (the kernels among them) linking it; an edited engine left the
        strategy's cached BSFC look-ups on the old map; and a user's helper calling ``interp1``
        kept the old one after isasim was edited or upgraded.  The stamp of a function whose module
        holds anything of isasim's (:func:`_uses_isasim`: isasim's own, and a user's file, notebook
        cell or zipped module that imports from isasim) is therefore its locator's own with
        :func:`sources_digest` (set on the locator numba makes for it, whatever its class): an
        edit to a compiled source compiles those functions anew once (numba rewrites each index it
        finds stale).  Other functions keep numba's stamp."""
        from numba.core import caching
        impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl")

        def init_wrapper_of(init):
            def noting_isasim(self, py_func):
                init(self, py_func)
                locator = getattr(self, "_locator", None)
                if locator is not None and _uses_isasim(py_func):
                    own = locator.get_source_stamp
                    locator.get_source_stamp = lambda: (own(), sources_digest())
            return noting_isasim

        _wrap_once(impl, "__init__", init_wrapper_of)

    from ._typing_memo import install as _install_typing_memo
    _install_typing_memo()       # numba's typing of operators on plain numbers, memoized (its docstring)

    #: The libraries (a function's qualified name) whose function passes numba skips:
    #: :func:`jit`'s ``function_passes=False``, the forward loops.
    NO_FUNCTION_PASSES: set = set()

    def _skip_function_passes():
        """Let numba skip its function passes on the libraries named in :data:`NO_FUNCTION_PASSES`.

        numba optimises a library twice: each function of its IR on its own as it is added (LLVM's
        function passes at -O3, "to reduce memory usage and improve module-level optimization"),
        then, when the library is finished, the whole module with its callees linked in (an -O0
        inlining pass for the reference-count pruner, then the full -O3 module pipeline, which
        runs the same function passes again on what the inliner made).  For the forward loop the
        first is redundant: its machine code, run alone, is as fast without it (docs/MODEL.md
        section 10, eighth part), and it is 0.6-0.9 s of the loop's own compile, which no second
        process shares.  Results are bit for bit (no pass changes a floating-point result without
        fast-math flags, which isasim never sets).  ``ISASIM_FUNCTION_PASSES=1`` keeps numba's way where a
        loop is compiled (the switch is not in numba's cache key: a cached loop is loaded as it was
        compiled, with the same numbers either way)."""
        from numba.core.codegen import CPUCodeLibrary
        if _set("ISASIM_FUNCTION_PASSES"):
            return

        def wrapper_of(optimize):
            def optimize_functions(self, ll_module):
                if self.name in NO_FUNCTION_PASSES:
                    ll_module.data_layout = self._codegen._data_layout     # (what numba's does first)
                    return None
                return optimize(self, ll_module)
            return optimize_functions

        _wrap_once(CPUCodeLibrary, "_optimize_functions", wrapper_of)

    #: Per thread: set while :func:`load` reads a kernel from numba's disk cache (:func:`_lazy_registries`).
    _LOADING = threading.local()

    def _symbols_for_machine_code(target_context):
        """Register with LLVM every symbol that machine code numba compiled may call and that numba's
        full start-up (the target context's ``refresh``) would register: the reference-counting
        runtime's (``rtsys.initialize``), the hash secret's (``numba.cpython.hashing`` at import) and
        any installed numba extension's (its ``numba_extensions`` entry point, which numba runs once a
        process: ``entrypoints.init_all``).  The rest of that start-up (the context's typing and
        lowering registries) serves compiling only.  tests/test_lazy_registries.py fails when numba's
        ``refresh`` registers a symbol that this does not, an extension's included (machine code
        calling a symbol LLVM does not know ends the process, SIGSEGV)."""
        from numba.core import entrypoints
        from numba.core.runtime import rtsys
        rtsys.initialize(target_context)
        import numba.cpython.hashing  # noqa: F401 - registers the hash secret's symbols
        entrypoints.init_all()

    def _lazy_registries():
        """Let :func:`load` read a kernel from numba's cache without numba's whole start-up.

        numba's cache read first refreshes the target context "to ensure it is initialized": it
        imports and installs every typing and lowering registry numba has (about 250), among them
        ``numba.np.arraymath``, which imports scipy.linalg to look for a BLAS.  Machine code read
        from the cache needs none of them, only the symbols it calls
        (:func:`_symbols_for_machine_code`); numba's compiler refreshes the context itself before
        anything is compiled (``CompilerBase.__init__``), so a process that compiles later loses
        nothing.  Both kernels in a fresh process, warm cache: 0.35-0.40 -> 0.07-0.08 s (docs/MODEL.md
        section 10, ninth part).  ``ISASIM_EAGER_REGISTRIES=1`` keeps numba's way."""
        from numba.core.caching import Cache
        if _set("ISASIM_EAGER_REGISTRIES"):
            return
        if not (hasattr(Cache, "_load_overload") and hasattr(Cache, "_guard_against_spurious_io_errors")):
            return                                   # numba's internals changed: its own way

        def wrapper_of(load_overload):
            def lazy_load_overload(self, sig, target_context):
                if not getattr(_LOADING, "active", False):
                    return load_overload(self, sig, target_context)
                _symbols_for_machine_code(target_context)
                with self._guard_against_spurious_io_errors():
                    return self._load_overload(sig, target_context)
            return lazy_load_overload

        _wrap_once(Cache, "load_overload", wrapper_of)

    for _install in (_stamp_with_sources, _whole_cache_writes, _skip_function_passes, _lazy_registries):
        try:
            _install()
        except (ImportError, AttributeError):  # numba's internals changed: numba's own writes, passes
            pass

    def jit(func=None, *, entry=False, function_passes=True, **kwargs):
        """numba.njit with the project's defaults (cached, no fastmath, no C wrapper).

        Returns a :class:`Compiled`: compiled callers call its machine code directly, and
        a call from Python goes to a second copy compiled on its first such call.
        ``entry=True`` returns a plain numba dispatcher instead, for a function that
        Python calls as an entry point (the kernels): it is compiled once, for Python.
        ``function_passes=False`` (an entry's): numba skips its first optimisation of each
        function's IR (:func:`_skip_function_passes`).
        """
        opts = {"cache": True, "nogil": True, "error_model": "numpy", "no_cfunc_wrapper": True}
        opts.update(kwargs)
        if func is None:
            return lambda f: jit(f, entry=entry, function_passes=function_passes, **kwargs)
        if opts["cache"] and not _cacheable(func):
            opts["cache"] = False
        if entry:
            if not function_passes:
                NO_FUNCTION_PASSES.add(func.__qualname__)
            return numba.njit(**opts)(func)
        return Compiled(func, opts)

    def _cacheable(func) -> bool:
        """Whether numba can cache ``func`` on disk: it needs the source file (or an IPython cell).  A
        function typed at the plain Python prompt, in ``python -c`` or through ``exec`` has none
        (numba raises "no locator available for file '<stdin>'" at decoration): it is compiled
        without the disk cache, once per process.  (Asked of numba only for such a pseudo-file, whose name
        starts with "<": a module's functions are cacheable, and asking costs time at import.)"""
        if not func.__code__.co_filename.startswith("<"):
            return True
        from numba.core.caching import FunctionCache
        try:
            FunctionCache(func)
        except RuntimeError:
            return False
        return True

    class Compiled:
        """A compiled function with two faces (see the module docstring, compile-time notes).

        ``inner``, a dispatcher without a CPython wrapper, is what compiled code calls: numba
        types a :class:`Compiled` found in a jitted function's globals as ``inner`` (a copy of
        the function named ``<name>__cc``, so that its cache files are its own).  A call
        from Python goes to ``python``, a dispatcher of a copy named ``<name>__py``, built and
        compiled on its first Python call; most functions never get one.  Attributes numba
        reads while compiling a caller (``targetoptions``...) are ``inner``'s; ``py_func`` is
        the function itself (numba's inlining reads it).
        """

        def __init__(self, func, opts):
            functools.update_wrapper(self, func)
            self.py_func = func
            self._opts = opts
            # its own numba cache files: numba's cache index does not record the wrappers, and a
            # dispatcher with a CPython wrapper (isasim before 919a66b, a plain numba.njit of the
            # function) that loaded this one's machine code crashed at its first Python call
            self.inner = numba.njit(**opts, no_cpython_wrapper=True)(_renamed(func, "__cc"))
            self._python = None

        @property
        def python(self):
            """The Python-callable dispatcher (built on first use), cached as ``<name>__py``."""
            if self._python is None:
                self._python = numba.njit(**self._opts)(_renamed(self.py_func, "__py"))
            return self._python

        def __call__(self, *args, **kwargs):
            if getattr(_PLAIN, "depth", 0):           # inside plain(...): the Python function
                return self.py_func(*args, **kwargs)
            return self.python(*args, **kwargs)

        def __getattr__(self, name):
            if name.startswith("__"):
                raise AttributeError(name)
            return getattr(self.inner, name)

        def __repr__(self):
            return f"<isasim compiled function {self.py_func.__module__}.{self.py_func.__qualname__}>"

        def __reduce__(self):
            # by reference where its module has it (as pickle does a function), else the Python
            # function and the options (cloudpickle, as dask uses it, sends a notebook's by value).
            # A script's or a notebook's (``__main__``): by name where that ``__main__`` has it (a
            # spawned child runs the script again), else by value (a dask worker's ``__main__``
            # is not the notebook), as numba's own dispatchers are pickled.
            name = (self.py_func.__module__, self.py_func.__qualname__)
            try:
                found = _by_name(*name) is self
            except (ImportError, AttributeError):
                found = False
            if found and name[0] != "__main__":
                return _by_name, name
            if found:
                from numba.core import serialize
                try:
                    return _from_main, (name[1], serialize.dumps((self.py_func, self._opts)))
                except Exception:          # noqa: BLE001 - not by value: by name (a spawned child)
                    return _by_name, name
            return Compiled, (self.py_func, self._opts)

    def _renamed(f, suffix):
        """A copy of the Python function ``f`` whose name (and so numba cache file) ends in ``suffix``."""
        copy = types.FunctionType(f.__code__, f.__globals__, f.__name__ + suffix, f.__defaults__, f.__closure__)
        copy.__qualname__ = f.__qualname__ + suffix
        copy.__module__ = f.__module__
        copy.__kwdefaults__ = f.__kwdefaults__
        copy.__doc__ = f.__doc__
        return copy

    def _by_name(module, qualname):
        import importlib
        obj = importlib.import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
        return obj

    _FROM_MAIN = {}       # pickled payload -> the Compiled rebuilt from it (once per process)

    def _from_main(qualname, payload):
        """A ``__main__`` Compiled: the one this process's ``__main__`` holds, else rebuilt by value."""
        try:
            found = _by_name("__main__", qualname)
        except (ImportError, AttributeError):
            found = None
        if isinstance(found, Compiled):
            return found
        if payload not in _FROM_MAIN:
            from numba.core import serialize
            _FROM_MAIN[payload] = Compiled(*serialize.loads(payload))
        return _FROM_MAIN[payload]

    @typeof_impl.register(Compiled)
    def _typeof_compiled(val, c):
        return nb_types.Dispatcher(val.inner)


def plain(fn):
    """``fn`` run as Python, with every compiled function it calls: for a one-off evaluation
    from Python (a run's set-up, a vehicle check), where compiling copies for Python
    (:attr:`Compiled.python`, about 0.1-0.3 s each on an empty cache) would cost more than
    running the Python.  ``fn`` itself without numba."""
    py = getattr(fn, "py_func", fn)
    if NO_JIT:
        return py

    @functools.wraps(py)
    def run(*args, **kwargs):
        _PLAIN.depth = getattr(_PLAIN, "depth", 0) + 1
        try:
            return py(*args, **kwargs)
        finally:
            _PLAIN.depth -= 1
    return run


def load(dispatcher, args) -> tuple[float, str]:
    """Make ``dispatcher`` ready for ``args`` before the timed call: ``(seconds, how)``.

    ``how`` is ``"in memory"`` (already compiled in this process, or plain Python),
    ``"cache"`` (read from numba's disk cache) or ``"compiled"`` (compiled now: the cache
    was empty or stale).  A run's ``wall_time_s`` is then the simulation alone and its
    ``load_time_s`` the cost of getting the machine code (issue 12: honest wall time)."""
    import time
    if NO_JIT:
        return 0.0, "in memory"
    if isinstance(dispatcher, Compiled):
        dispatcher = dispatcher.python
    key = _fingerprint(args)
    ready = _READY.setdefault(dispatcher, set())
    if key is not None and key in ready:
        return 0.0, "in memory"
    sig = tuple(numba.typeof(a) for a in args)
    if any(tuple(s) == sig for s in dispatcher.signatures):
        how, elapsed = "in memory", 0.0
    else:
        hits = sum(dispatcher.stats.cache_hits.values())
        start = time.perf_counter()
        _LOADING.active = True                    # a cache read without numba's whole start-up
        try:
            dispatcher.compile(sig)
        finally:
            _LOADING.active = False
        elapsed = time.perf_counter() - start
        how = "cache" if sum(dispatcher.stats.cache_hits.values()) > hits else "compiled"
    if key is not None:
        ready.add(key)
    return elapsed, how


def is_ready(dispatcher, args) -> bool:
    """Whether :func:`load` has made ``dispatcher`` ready for the types of ``args`` in this process (by
    their fingerprint, without typing them)."""
    key = _fingerprint(args)
    return key is not None and key in _READY.get(dispatcher, ())


#: dispatcher -> the fingerprints of the argument types :func:`load` has made it ready for.
_READY: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _fingerprint(args):
    """numba's own fingerprint of the arguments' types (what its dispatcher keys its type cache on: the
    record classes, dtypes, dimensions, layouts and read-only flags), about 20 us against 0.5 ms for
    ``numba.typeof`` of a run's arguments; None where numba cannot take one (then ``typeof``)."""
    try:
        from numba._dispatcher import compute_fingerprint
        return compute_fingerprint(tuple(args))
    except Exception:                      # noqa: BLE001 - numba's internals changed, or a value it cannot key
        return None
