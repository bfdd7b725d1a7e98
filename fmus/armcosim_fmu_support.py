"""Shared scaffolding for the armcosim pythonfmu slaves (bundled into every FMU).

A slave declares each variable once, with its unit, description and (for outputs) the
inputs it depends on; ``build_fmus.py`` reads :attr:`DeclaringSlave.fmu_meta` to write a
complete modelDescription (units, ModelStructure dependencies, InitialUnknowns).

The FMU state (get/set/serialize) is the whole internal state named in
``self.state_fields``, not only the registered variables.

Every method pythonfmu's C library calls is wrapped (:func:`_fmi_entry`) so that an
exception escaping it leaves the instance safe to free: pythonfmu 0.7 releases the
instance, its class and its log queue when an exception escapes (``handle_py_exception``
calls ``cleanPyObject``) and releases them again in ``fmi2FreeInstance``; the wrapper
takes one extra reference to each of the three first, so the two releases free them once.

The Real gets and sets are what a master calls most (issue 29: about ten FMI calls per
communication step per FMU, each into Python): ``get_real`` reads a list of value references it
has been asked for before by a plan (runs of getters that read consecutive elements of one
container, ``armcosim_part``, as one slice), ``set_real`` stores the values of plain item
setters itself and drops the caches they name once per call. Both give the values, and leave
the state, that calling each variable's getter or setter in turn gives.

The FMU's loader (``tools/fmubuild/loader/pythonfmu_loader.c``) calls ``get_real``, ``set_real``
and ``do_step`` itself when it can (issue 29): the same methods, with the same arguments, without
pythonfmu's per-call work (a format-string method lookup, a Python list built per call, four
strings allocated to look at the log queue). An instance announces itself to the loader in
``__init__`` (:data:`_CREATED`, per thread, in the module ``armcosim_fmu_announce``) and gives it the plain methods and its log queue
(:meth:`DeclaringSlave._armcosim_fast_entries`). Whenever such a call logs or raises, the loader
hands the rest to pythonfmu: messages are forwarded by an empty ``fmi2GetReal`` through it, an
exception is kept in ``_armcosim_deferred`` and raised by the same call made through pythonfmu
(the wrapper of :func:`_fmi_entry` raises it before running anything), so that pythonfmu reports
it and releases what it releases exactly as when it made the call itself.
"""
import copy
import functools
import json
import sys
import threading
import types

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}

#: The instance methods pythonfmu 0.7's C library calls (PySlaveInstance.cpp).
FMI_METHODS = ("setup_experiment", "enter_initialization_mode", "exit_initialization_mode",
               "do_step", "terminate", "get_real", "get_integer", "get_boolean", "get_string",
               "set_real", "set_integer", "set_boolean", "set_string", "_get_fmu_state",
               "_set_fmu_state")


def _hold_references(slave):
    """One more reference to what pythonfmu releases when an exception escapes a call."""
    import ctypes
    incref = ctypes.pythonapi.Py_IncRef
    for obj in (slave, type(slave), slave._get_log_queue()):
        incref(ctypes.py_object(obj))


def _fmi_entry(fn):
    """Wrap an FMI-facing method: an exception escaping the outermost such call first takes
    the references pythonfmu will release twice (see the module docstring).

    The outermost call is found only when an exception escapes (:func:`_is_outermost`): a call
    that returns costs one ``try`` (these wrappers run at every FMI call, about ten per
    communication step per FMU; issue 29)."""
    if getattr(fn, "__armcosim_fmi_entry__", False):
        return fn

    @functools.wraps(fn)
    def method(self, *args, **kwargs):
        try:
            if self._armcosim_deferred is not None:       # raised in the loader's call: see the module docstring
                exc, self._armcosim_deferred = self._armcosim_deferred, None
                raise exc
            return fn(self, *args, **kwargs)
        except BaseException:
            if _is_outermost(self, sys._getframe()):
                _hold_references(self)
            raise
    method.__armcosim_fmi_entry__ = True
    _ENTRY_CODES.add(method.__code__)
    return method


#: the code objects of the :func:`_fmi_entry` wrappers (one: every wrapper is the same function)
_ENTRY_CODES = set()

#: thread id -> the instance last created on that thread, taken by the FMU's loader right after
#: pythonfmu's fmi2Instantiate (or fmi2Reset) created it there (see the module docstring). One
#: dictionary for the process, in a module of a fixed name: every FMU bundles this module under
#: a name of its own (tools/fmubuild/python_fmus.py), and each loader looks in the same place.
_CREATED = sys.modules.setdefault("armcosim_fmu_announce", types.ModuleType(
    "armcosim_fmu_announce", "armcosim pythonfmu slaves announced to their FMU's loader")).__dict__.setdefault(
    "created", {})

#: the methods the loader calls itself, in the order :meth:`DeclaringSlave._armcosim_fast_entries` gives them
FAST_METHODS = ("get_real", "set_real", "do_step")


def _is_outermost(slave, frame):
    """True unless a frame above ``frame`` is an FMI-entry wrapper of the same ``slave``
    (a wrapped method called from inside another one: the outer one takes the references)."""
    frame = frame.f_back
    while frame is not None:
        if frame.f_code in _ENTRY_CODES and frame.f_locals.get("self") is slave:
            return False
        frame = frame.f_back
    return True


def _plain(method):
    """``method`` without its :func:`_fmi_entry` wrapper."""
    return getattr(method, "__wrapped__", method)


def _gather_plan(getters):
    """How :func:`_gather` reads the values of ``getters``, in order: ``(source, k0, k1)`` for a run
    of getters that are parts ``source()[k]``, k = k0 .. k1 - 1 (see :meth:`DeclaringSlave.item_source`),
    ``(getter, None, None)`` for any other."""
    plan = []
    for g in getters:
        part = getattr(g, "armcosim_part", None)
        if part is not None and type(part[1]) is int:
            source, k = part
            if plan and plan[-1][0] is source and plan[-1][2] == k:
                plan[-1][2] = k + 1
            else:
                plan.append([source, k, k + 1])
        else:
            plan.append([g, None, None])
    return [tuple(p) for p in plan]


def _gather(plan):
    """The values the getters of ``plan`` (:func:`_gather_plan`) give once initialisation has ended."""
    out = []
    for source, k0, k1 in plan:
        if k0 is None:
            out.append(source())
        else:
            c = source()
            out += c[k0:k1] if type(c) in (list, tuple) else [c[k] for k in range(k0, k1)]
    return out


def _ends_initialisation(fn):
    """``exit_initialization_mode`` that sets ``self.initialized`` once it has succeeded (no
    exception, not False), for every slave: fixed parameters refuse from then on."""
    if getattr(fn, "__armcosim_ends_init__", False):
        return fn

    @functools.wraps(fn)
    def method(self, *args, **kwargs):
        result = fn(self, *args, **kwargs)
        if result is not False:
            self.initialized = True
        return result
    method.__armcosim_ends_init__ = True
    return method


class DeclaringSlave(Fmi2Slave):
    """Fmi2Slave with declarative variables and a whole-state FMU state."""

    #: an exception escaping an FMI call leaves the instance safe to free (read by our master)
    armcosim_exception_safe = True
    #: an exception raised in a call the loader made itself, raised again by the same call through pythonfmu
    _armcosim_deferred = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "exit_initialization_mode" in cls.__dict__:
            cls.exit_initialization_mode = _ends_initialisation(cls.__dict__["exit_initialization_mode"])
        for name in FMI_METHODS:
            if name in cls.__dict__:
                setattr(cls, name, _fmi_entry(cls.__dict__[name]))

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.fmu_meta = {}
        self.state_fields = ()
        self.initialized = False      # set by a slave at the end of exit_initialization_mode
        self._start_cache = None
        # value reference -> getter / setter of every Real, for the fast get_real/set_real
        self._real_get = {}
        self._real_set = {}
        self._get_plans = {}          # tuple of value references -> plan of get_real (once initialised)
        self._set_plans = {}          # tuple of value references -> (attr, keys, caches) of set_real
        # value reference -> (attr, key, caches) of the Reals set by a plain item_setter
        self._real_items = {}
        _CREATED[threading.get_ident()] = self

    def _armcosim_fast_entries(self):
        """What the loader calls in pythonfmu's place (see the module docstring): the methods of
        :data:`FAST_METHODS` without their :func:`_fmi_entry` wrappers (an exception in them is
        no exception escaping into pythonfmu), bound to this instance, and the log queue
        pythonfmu forwards messages from."""
        cls = type(self)
        self._armcosim_fast_path = True         # (read by tests/fmu/test_fastpath.py)
        plain = tuple(_plain(getattr(cls, name)).__get__(self, cls) for name in FAST_METHODS)
        return (self._get_real_fast,) + plain[1:] + (self._get_log_queue(),)

    def _armcosim_get_plan(self, vrs):
        """How the loader may read the Reals ``vrs`` once initialisation has ended: the plan
        ``get_real`` reads them by (:func:`_gather_plan`), as a tuple of ``(0, attr, k0, k1)``
        (elements k0 .. k1 - 1 of ``self.<attr>``), ``(1, source, k0, k1)`` (of ``source()``) and
        ``(2, getter, 0, 0)`` (the value ``getter()``); each value converted with
        ``PyFloat_AsDouble``, as ``float()`` does. None before initialisation has ended or when a
        reference is no Real's (the loader calls ``get_real``, which says so)."""
        if not self.initialized:
            return None
        get = self._real_get
        try:
            getters = [get[vr] for vr in vrs]
        except KeyError:
            return None
        plan = []
        for source, k0, k1 in _gather_plan(getters):
            if k0 is None:
                plan.append((2, source, 0, 0))
            else:
                attr = getattr(source, "armcosim_attr", None)
                plan.append((0, attr, k0, k1) if attr is not None else (1, source, k0, k1))
        return tuple(plan)

    def _armcosim_set_plan(self, vrs):
        """How the loader may set the Reals ``vrs`` without entering Python: ``(attr, keys,
        clears)`` when each is a plain :meth:`item_setter` item of one list ``self.<attr>`` with
        integer keys (then ``set_real`` does exactly this: ``getattr(self, attr)[key] = value``
        for each in turn, then ``setattr(self, name, None)`` for each cache in ``clears``),
        else None (the loader calls ``set_real``)."""
        plan = self._item_plan(vrs)
        if plan is None or type(getattr(self, plan[0], None)) is not list \
                or not all(type(key) is int for key in plan[1]):
            return None
        return plan

    def _item_plan(self, vrs):
        """``(attr, keys, clears)`` when every reference of ``vrs`` is a plain :meth:`item_setter`
        item of one container ``self.<attr>`` (what ``set_real`` then does in one loop), else None."""
        items = [self._real_items.get(vr) for vr in vrs]
        if not items or None in items or len({item[0] for item in items}) != 1:
            return None
        return (items[0][0], tuple(item[1] for item in items),
                tuple(dict.fromkeys(name for item in items for name in item[2])))

    def _get_real_fast(self, vrs):
        """``get_real`` for the loader, which converts each value with ``PyFloat_AsDouble`` as
        pythonfmu does: a tuple of references asked for before is read by its plan and the values
        are returned as they are, without a ``float()`` each (the same doubles: ``float(x)`` is
        what ``PyFloat_AsDouble`` computes). A value that is no number makes the loader call
        ``get_real`` through pythonfmu, which raises as ever; anything else is ``get_real``."""
        if self.initialized:
            plan = self._get_plans.get(vrs)
            if plan is not None:
                got = _gather(plan)
                if len(got) == len(vrs):
                    return got
        return _plain(type(self).get_real)(self, vrs)

    # -- declarations -------------------------------------------------------------------------
    def _declare(self, name, causality, variability, getter, setter, unit, description,
                 type_name="Real", depends=None, minimum=None, maximum=None):
        cls = _TYPES[type_name]
        var = cls(name, causality=causality, variability=variability, description=description,
                  getter=getter, setter=setter)
        self.register_variable(var, nested=False)
        if type_name == "Real":
            self._real_get[var.value_reference] = getter
            if setter is not None:
                self._real_set[var.value_reference] = setter
                item = getattr(setter, "armcosim_item", None)
                if item is not None:
                    self._real_items[var.value_reference] = item
        self.fmu_meta[name] = {"unit": unit, "depends": depends, "min": minimum,
                               "max": maximum, "type": type_name}

    def parameter(self, name, getter, setter, *, unit, description, tunable=False,
                  type_name="Real", minimum=None, maximum=None):
        """Declare a parameter (fixed unless ``tunable``).

        A fixed parameter's setter refuses once initialisation has ended (``self.initialized``,
        set when ``exit_initialization_mode`` succeeds): the value is kept, the FMU logs the
        refusal and the call fails, as its modelDescription (variability "fixed") and FMI 2.0
        say (pythonfmu 0.7 turns the exception into fmi2Fatal; the instance stays safe to free)."""
        if not tunable and setter is not None:
            setter = self._fixed_setter(name, setter)
        self._declare(name, Fmi2Causality.parameter,
                      Fmi2Variability.tunable if tunable else Fmi2Variability.fixed,
                      getter, setter, unit, description, type_name, None, minimum, maximum)

    def _fixed_setter(self, name, setter):
        """``setter`` refusing after initialisation (see :meth:`parameter`)."""
        def set_value(value):
            if self.initialized:
                msg = (f"{type(self).__name__}: parameter {name} is fixed and cannot be set after "
                       f"initialisation")
                self.fail(msg)
                raise ValueError(msg)
            setter(value)
        return set_value

    def vector_parameter(self, name, n, *, attr=None, first=0, unit, description, **options):
        """Declare the parameters ``name[1]`` .. ``name[n]``: elements ``first`` .. ``first + n - 1``
        of the list ``self.<attr>`` (default ``name``); ``{j}`` in ``description`` is the index
        (1-based)."""
        attr = name if attr is None else attr
        for j in range(1, n + 1):
            self.parameter(indexed(name, j), self.item_getter(attr, first + j - 1),
                           self.item_setter(attr, first + j - 1), unit=unit,
                           description=description.format(j=j), **options)

    def keyed_parameters(self, attr, rows, *, unit=None, nonnegative=(), suffix="", setter=None,
                         **options):
        """Declare one parameter per row ``(name, unit, description)`` (``(name, description)``
        when ``unit`` is given for all): the element ``self.<attr>[name]``, set through
        ``setter(attr, name)`` (default :meth:`item_setter`); those in ``nonnegative`` get
        minimum 0 (all of them if it is True); ``suffix`` is appended to every description."""
        make_setter = self.item_setter if setter is None else setter
        for row in rows:
            name, vunit, desc = (row[0], unit, row[1]) if unit is not None else row
            self.parameter(name, self.item_getter(attr, name), make_setter(attr, name), unit=vunit,
                           description=desc + suffix,
                           minimum=0.0 if nonnegative is True or name in nonnegative else None,
                           **options)

    def input(self, name, getter, setter, *, unit, description):
        """Declare a continuous real input."""
        self._declare(name, Fmi2Causality.input, Fmi2Variability.continuous, getter, setter,
                      unit, description)

    def vector_input(self, name, n, attr, setter, *, first=0, unit, description):
        """Declare the inputs ``name[1]`` .. ``name[n]``: elements ``first`` .. ``first + n - 1``
        of the list ``self.<attr>``, set through ``setter(index)``; ``{j}`` in ``description``
        is the index (1-based)."""
        for j in range(1, n + 1):
            self.input(indexed(name, j), self.item_getter(attr, first + j - 1), setter(first + j - 1),
                       unit=unit, description=description.format(j=j))

    def output(self, name, getter, *, unit, description, depends=(), initial_depends=None):
        """Declare a continuous real output depending directly on the inputs ``depends``.

        ``initial_depends`` lists the inputs it depends on in initialisation mode when they
        differ from ``depends`` (the parameters are always listed).
        """
        self._declare(name, Fmi2Causality.output, Fmi2Variability.continuous, getter, None,
                      unit, description, depends=tuple(depends))
        if initial_depends is not None:
            self.fmu_meta[name]["initial_depends"] = tuple(initial_depends)

    def vector_output(self, name, n, getter, *, unit, description, depends=(), **options):
        """Declare the outputs ``name[1]`` .. ``name[n]``; ``getter(i)`` gives the getter of
        element i (0-based), ``{j}`` in ``description`` is the index (1-based), ``depends`` is
        the inputs all depend on, or ``depends(j)`` those of element j."""
        for j in range(1, n + 1):
            self.output(indexed(name, j), getter(j - 1), unit=unit, description=description.format(j=j),
                        depends=depends(j) if callable(depends) else depends, **options)

    def joint_outputs(self, names, descriptions, *, depends):
        """The outputs of a two-joint plant's state ``self.x = (q1, q2, dq1, dq2)``: angles
        ``names[0][1..2]`` (rad), rates ``names[1][1..2]`` (rad/s) and accelerations
        ``names[2][1..2]`` (rad/s2, ``self._acc_getter(i)``, depending on the inputs
        ``depends``); ``descriptions`` has one per name, ``{j}`` the joint."""
        angle, rate, acceleration = names
        self.vector_output(angle, 2, lambda i: self.item_getter("x", i), unit="rad", description=descriptions[0])
        self.vector_output(rate, 2, lambda i: self.item_getter("x", i + 2), unit="rad/s",
                           description=descriptions[1])
        self.vector_output(acceleration, 2, self._acc_getter, unit="rad/s2", depends=depends,
                           description=descriptions[2])

    # -- fast real access ---------------------------------------------------------------------
    # The master reads every output at every communication point, so these two run about
    # 40 times per step per FMU. pythonfmu's versions look each variable up in an OrderedDict
    # and isinstance-check it; ours look the getter/setter up in a dict built at declaration
    # and fall back to pythonfmu's (which raises its TypeError) for anything not a Real.
    def get_real(self, vrs):
        # once initialised, a list of references asked for before is read by its plan (runs of
        # parts of one source as one slice, see item_source): a master asks for the same lists
        # at every step
        if self.initialized:
            key = tuple(vrs)
            plan = self._get_plans.get(key)
            if plan is not None:
                got = _gather(plan)
                if len(got) == len(key):        # (a shorter container: the getters raise, below)
                    return list(map(float, got))
        get = self._real_get
        try:
            getters = [get[vr] for vr in vrs]
        except KeyError:
            return super().get_real(vrs)
        if self.initialized:
            if len(self._get_plans) >= 64:
                self._get_plans.clear()
            self._get_plans[key] = _gather_plan(getters)
        return [float(f()) for f in getters]

    def set_real(self, vrs, values):
        # a plain item setter's value is stored here and the caches it drops are dropped once,
        # at the end (or before the next setter of another kind runs): a master sets a dozen
        # inputs that all drop the same cache
        key = tuple(vrs)
        plan = self._set_plans.get(key)
        if plan is not None:                # every reference a plain item of one container
            attr, keys, clears = plan
            container = getattr(self, attr)
            try:
                for k, value in zip(keys, values):
                    container[k] = value
            finally:
                for name in clears:
                    setattr(self, name, None)
            return
        put, items = self._real_set, self._real_items
        try:
            setters = [put[vr] for vr in vrs]
        except KeyError:
            return super().set_real(vrs, values)
        plan = self._item_plan(vrs)
        if plan is not None:
            if len(self._set_plans) >= 64:
                self._set_plans.clear()
            self._set_plans[key] = plan
        clears = ()
        try:
            for vr, f, value in zip(vrs, setters, values):
                item = items.get(vr)
                if item is None:
                    for name in clears:
                        setattr(self, name, None)
                    clears = ()
                    f(value)
                    continue
                attr, key, names = item
                getattr(self, attr)[key] = value
                if names and names is not clears:
                    clears = names if not clears else tuple(dict.fromkeys(clears + names))
        finally:
            for name in clears:
                setattr(self, name, None)

    # -- plumbing shared by the slaves ----------------------------------------------------------
    #: cache attributes set to None by :meth:`item_setter` / :meth:`attr_setter` (the values
    #: derived from parameters and inputs); a slave lists its own
    caches = ()

    def item_getter(self, attr, key):
        """Getter of ``getattr(self, attr)[key]`` (looked up at call time: the container may be replaced)."""
        get = lambda: getattr(self, attr)[key]    # noqa: E731
        get.armcosim_part = (self.item_source(attr), key)
        return get

    def item_source(self, attr):
        """``() -> getattr(self, attr)``, one per attribute: the source of the parts read by
        :meth:`item_getter` (a getter's ``armcosim_part = (source, key)`` says that, once
        initialisation has ended, it returns ``source()[key]``; ``get_real`` reads runs of
        consecutive keys of one source as one slice)."""
        sources = self.__dict__.setdefault("_sources", {})
        source = sources.get(attr)
        if source is None:
            source = sources[attr] = lambda: getattr(self, attr)
            source.armcosim_attr = attr         # what the loader reads in its place
        return source

    def item_setter(self, attr, key, *, clears=None):
        """Setter of ``getattr(self, attr)[key]`` that drops the caches ``clears`` (default :attr:`caches`)."""
        names = self.caches if clears is None else tuple(clears)

        def set_value(value):
            getattr(self, attr)[key] = value
            for name in names:
                setattr(self, name, None)
        set_value.armcosim_item = (attr, key, names)    # what set_real does in its place
        return set_value

    def attr_setter(self, attr, *, convert=None, clears=None):
        """Setter of ``self.<attr>`` (through ``convert``) that drops the caches ``clears``."""
        names = self.caches if clears is None else tuple(clears)

        def set_value(value):
            setattr(self, attr, convert(value) if convert is not None else value)
            for name in names:
                setattr(self, name, None)
        return set_value

    def cached_getter(self, cache, compute, i):
        """Getter of element ``i`` of ``self.<cache>``, filled by ``compute()`` when it is None."""
        def get():
            values = getattr(self, cache)
            if values is None:
                values = compute()
                setattr(self, cache, values)
            return values[i]
        sources = self.__dict__.setdefault("_sources", {})
        source = sources.get(("cached", cache))
        if source is None:
            def source():
                values = getattr(self, cache)
                if values is None:
                    values = compute()
                    setattr(self, cache, values)
                return values
            sources[("cached", cache)] = source
        get.armcosim_part = (source, i)
        return get

    def start_value_getter(self, attr, i, start_values):
        """Getter of ``getattr(self, attr)[i]`` that, until initialisation ends, returns element
        ``i`` of ``start_values()`` instead (FMI 2.0: outputs read in initialisation mode are the
        values at the start time). The start values are cached in ``_start_cache``, which a
        slave lists in :attr:`caches` so that a parameter change recomputes them."""
        def get():
            if self.initialized:
                return getattr(self, attr)[i]
            if self._start_cache is None:
                self._start_cache = start_values()
            return self._start_cache[i]
        get.armcosim_part = (self.item_source(attr), i)     # once initialisation has ended
        return get

    def fail(self, message):
        """Report a failure through the FMU logger; the caller returns False (fmi2Discard)."""
        self.log(message, Fmi2Status.error, "logStatusError")
        return False

    # -- whole-state FMU state ----------------------------------------------------------------
    def _get_fmu_state(self):
        return {name: copy.deepcopy(getattr(self, name)) for name in self.state_fields}

    def _set_fmu_state(self, state):
        if "__not_an_fmu_state__" in state:
            raise ValueError(f"the serialized FMU state cannot be read: {state['__not_an_fmu_state__']}")
        for name, value in state.items():
            if name not in self.state_fields:
                raise KeyError(f"unknown FMU state field {name!r}")
            setattr(self, name, copy.deepcopy(value))
        self.on_state_restored()

    def on_state_restored(self):
        """Hook after a state was set: drop every cache (a slave may extend it)."""
        for name in self.caches:
            setattr(self, name, None)

    @staticmethod
    def _fmu_state_to_bytes(state):
        return json.dumps(state, sort_keys=True, allow_nan=True).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data):
        # called on the class, where no exception may escape (see the module docstring):
        # bytes that are no state become a state that _set_fmu_state rejects with the reason
        try:
            return json.loads(data.decode("utf-8"))
        except ValueError as exc:
            return {"__not_an_fmu_state__": f"{type(exc).__name__}: {exc}"}


for _name in FMI_METHODS:
    setattr(DeclaringSlave, _name, _fmi_entry(getattr(DeclaringSlave, _name)))
del _name


class TrajectorySlave(DeclaringSlave):
    """A slave whose outputs are a function of time only (the desired trajectories).

    ``self.q`` holds the outputs at ``self.time``; a subclass implements ``_values(t)`` (the
    outputs at time t, ValueError where they do not exist) and declares each output with
    :meth:`_qget`. Before initialisation ends the outputs are the values at the start time;
    a step evaluates at its end point and commits only on success. ``self.stop`` is the stop
    time given to setupExperiment (None if undefined).
    """

    caches = ("_start_cache",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.elbow = 1
        self.time = 0.0
        self.stop = None

    def _qget(self, i):
        return self.start_value_getter("q", i, self._start_values)

    def _start_values(self):
        # an unreachable start point keeps the old values: exitInitializationMode reports it
        try:
            return self._values(self.time)
        except ValueError:
            return list(self.q)

    def _evaluate(self, t):
        self.q = self._values(t)

    def _check_elbow(self):
        """Report and raise unless the Integer parameter ``elbow`` is +1 or -1."""
        if self.elbow not in (-1, 1):
            msg = f"{type(self).__name__}: parameter elbow must be +1 or -1, got {self.elbow}"
            self.fail(msg)
            raise ValueError(msg)

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time
        self.stop = stop_time
        self._start_cache = None

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        try:
            self._evaluate(t)
        except ValueError as exc:
            return self.fail(f"{type(self).__name__}: {exc}")
        self.time = t
        return True


def indexed(name, i):
    """FMI structured name of element i (1-based): ``indexed('phi', 1) -> 'phi[1]'``."""
    return f"{name}[{i}]"


def indexed_names(i, *names):
    """Element i of each of ``names``: ``indexed_names(1, 'phi', 'phi_d') -> ('phi[1]', 'phi_d[1]')``."""
    return tuple(indexed(name, i) for name in names)
