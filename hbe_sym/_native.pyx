# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Thin caller of generated C functions (CasADi's fixed signature).

Every generated function has the signature

    int f(const double** arg, double** res, long long* iw, double* w, int mem)

(CasADi code generation; the caller owns all memory). A :class:`CFunction` holds one such
function pointer, taken from a shared library loaded by :mod:`ctypes`, with its input and
output sizes and its own work arrays, and calls it on numpy arrays with about a microsecond of
overhead. Inputs may be batched: a 2-D input of shape (N, size) runs the function N times in
C; 1-D inputs are broadcast over the batch.
"""

import numpy as np
cimport numpy as cnp
from libc.stdlib cimport malloc, free
from libc.stdint cimport uintptr_t
from libc.math cimport isfinite

cnp.import_array()

ctypedef int (*cfun_t)(const double** arg, double** res, long long* iw, double* w, int mem) noexcept nogil

DEF MAXIO = 16


cdef inline Py_ssize_t _first_nonfinite(const double* x, Py_ssize_t n) noexcept nogil:
    cdef Py_ssize_t i
    for i in range(n):
        if not isfinite(x[i]):
            return i
    return -1


cdef int _raise_nonfinite(const double* x, Py_ssize_t i, Py_ssize_t n, str fname, str what, str name,
                          Py_ssize_t row) except -1:
    where = f"row {i // row}, entry {i % row}" if n > row else f"entry {i}"
    raise FloatingPointError(f"{fname}: {what} {name!r} is not finite at {where} (value {x[i]})")


cdef class CFunction:
    """A generated C function with fixed sizes.

    Parameters
    ----------
    address : int, the function's address in a loaded library.
    name : str.  in_sizes, out_sizes : sequences of int (dense sizes of inputs/outputs).
    sz_arg, sz_res, sz_iw, sz_w : work sizes reported by the generated ``<name>_work``.
    in_names, out_names : names used in error messages.
    check_finite : raise ``FloatingPointError`` naming the entry when an input or an output
        is NaN or infinite (a loop in C, about a nanosecond per entry).
    check_inputs : per input, whether to check it (default all; trusted parameter vectors
        need not be checked on every call).
    """

    cdef cfun_t f
    cdef readonly str name
    cdef readonly tuple in_sizes, out_sizes, in_names, out_names
    cdef public bint check_finite
    cdef int n_in, n_out
    cdef Py_ssize_t isz[MAXIO]
    cdef Py_ssize_t osz[MAXIO]
    cdef bint check_in[MAXIO]
    cdef const double** arg
    cdef double** res
    cdef long long* iw
    cdef double* w
    cdef object owner  # keeps the library loaded

    def __cinit__(self, uintptr_t address, str name, in_sizes, out_sizes,
                  Py_ssize_t sz_arg, Py_ssize_t sz_res, Py_ssize_t sz_iw, Py_ssize_t sz_w, owner=None,
                  in_names=None, out_names=None, bint check_finite=True, check_inputs=None):
        if address == 0:
            raise ValueError(f"{name}: null function address")
        if len(in_sizes) > MAXIO or len(out_sizes) > MAXIO:
            raise ValueError(f"{name}: too many inputs/outputs")
        self.f = <cfun_t> address
        self.name = name
        self.in_sizes = tuple(int(s) for s in in_sizes)
        self.out_sizes = tuple(int(s) for s in out_sizes)
        self.n_in = len(in_sizes)
        self.n_out = len(out_sizes)
        self.in_names = tuple(in_names) if in_names is not None else tuple(f"in{k}" for k in range(self.n_in))
        self.out_names = tuple(out_names) if out_names is not None else tuple(f"out{k}" for k in range(self.n_out))
        self.check_finite = check_finite
        for k in range(self.n_in):
            self.check_in[k] = True if check_inputs is None else bool(check_inputs[k])
        for k in range(self.n_in):
            self.isz[k] = self.in_sizes[k]
        for k in range(self.n_out):
            self.osz[k] = self.out_sizes[k]
        sz_arg = max(sz_arg, self.n_in)
        sz_res = max(sz_res, self.n_out)
        self.arg = <const double**> malloc(sizeof(double*) * sz_arg)
        self.res = <double**> malloc(sizeof(double*) * sz_res)
        self.iw = <long long*> malloc(sizeof(long long) * max(sz_iw, 1))
        self.w = <double*> malloc(sizeof(double) * max(sz_w, 1))
        if not self.arg or not self.res or not self.iw or not self.w:
            raise MemoryError(name)
        self.owner = owner

    def __dealloc__(self):
        free(self.arg)
        free(self.res)
        free(self.iw)
        free(self.w)

    def __repr__(self):
        return f"CFunction({self.name!r}, in={self.in_sizes}, out={self.out_sizes})"

    def __call__(self, *args):
        """Evaluate; returns one array or a tuple of arrays (batched if any input is 2-D)."""
        cdef int k, r
        cdef Py_ssize_t n, bad, batch = -1
        cdef cnp.ndarray a
        cdef list ins = []
        cdef double* ip[MAXIO]
        cdef Py_ssize_t istride[MAXIO]
        cdef double* op[MAXIO]
        if len(args) != self.n_in:
            raise TypeError(f"{self.name} takes {self.n_in} inputs, got {len(args)}")
        for k in range(self.n_in):
            x = args[k]
            # fast path: already a C-contiguous float64 array
            if cnp.PyArray_Check(x) and cnp.PyArray_TYPE(<cnp.ndarray> x) == cnp.NPY_DOUBLE and \
                    cnp.PyArray_IS_C_CONTIGUOUS(<cnp.ndarray> x):
                a = <cnp.ndarray> x
            else:
                a = np.ascontiguousarray(x, dtype=np.float64)
            if a.ndim == 1:
                if a.shape[0] != self.isz[k]:
                    raise ValueError(f"{self.name}: {self.in_names[k]} must have shape ({self.isz[k]},) or "
                                     f"(N, {self.isz[k]}); got {(<object> a).shape}")
                istride[k] = 0
            elif a.ndim == 2:
                if a.shape[1] != self.isz[k]:
                    raise ValueError(f"{self.name}: {self.in_names[k]} must have shape ({self.isz[k]},) or "
                                     f"(N, {self.isz[k]}); got {(<object> a).shape}")
                if batch >= 0 and a.shape[0] != batch:
                    raise ValueError(f"{self.name}: batch sizes {batch} and {a.shape[0]} disagree "
                                     f"({self.in_names[k]})")
                batch = a.shape[0]
                istride[k] = self.isz[k]
            else:
                raise ValueError(f"{self.name}: {self.in_names[k]} must have shape ({self.isz[k]},) or "
                                 f"(N, {self.isz[k]}); got {(<object> a).shape}")
            ins.append(a)
            ip[k] = <double*> cnp.PyArray_DATA(a)
            if self.check_finite and self.check_in[k]:
                bad = _first_nonfinite(ip[k], cnp.PyArray_SIZE(a))
                if bad >= 0:
                    _raise_nonfinite(ip[k], bad, cnp.PyArray_SIZE(a), self.name, "input", self.in_names[k], self.isz[k])
        cdef list outs = []
        cdef cnp.npy_intp dims[2]
        for r in range(self.n_out):
            if batch >= 0:
                dims[0] = batch
                dims[1] = self.osz[r]
                a = cnp.PyArray_EMPTY(2, dims, cnp.NPY_DOUBLE, 0)
            else:
                dims[0] = self.osz[r]
                a = cnp.PyArray_EMPTY(1, dims, cnp.NPY_DOUBLE, 0)
            outs.append(a)
            op[r] = <double*> cnp.PyArray_DATA(a)
        cdef int status = 0
        cdef Py_ssize_t nb = 1 if batch < 0 else batch
        with nogil:
            for n in range(nb):
                for k in range(self.n_in):
                    self.arg[k] = ip[k] + n * istride[k]
                for r in range(self.n_out):
                    self.res[r] = op[r] + (n * self.osz[r] if batch >= 0 else 0)
                status = self.f(self.arg, self.res, self.iw, self.w, 0)
                if status != 0:
                    break
        if status != 0:
            raise RuntimeError(f"{self.name} returned error status {status}")
        if self.check_finite:
            for r in range(self.n_out):
                bad = _first_nonfinite(op[r], nb * self.osz[r])
                if bad >= 0:
                    _raise_nonfinite(op[r], bad, nb * self.osz[r], self.name, "output", self.out_names[r], self.osz[r])
        if self.n_out == 1:
            return outs[0]
        return tuple(outs)

    def call_into(self, tuple args, tuple outs):
        """Evaluate into preallocated 1-D float64 contiguous outputs (no allocation)."""
        cdef int k
        cdef cnp.ndarray a
        if len(args) != self.n_in or len(outs) != self.n_out:
            raise TypeError(f"{self.name}: wrong number of inputs or outputs")
        for k in range(self.n_in):
            a = args[k]
            if a.dtype != np.float64 or not a.flags.c_contiguous or a.size != self.isz[k]:
                raise ValueError(f"{self.name}: input {k} must be float64 contiguous of size {self.isz[k]}")
            self.arg[k] = <const double*> cnp.PyArray_DATA(a)
        for k in range(self.n_out):
            a = outs[k]
            if a.dtype != np.float64 or not a.flags.c_contiguous or a.size != self.osz[k]:
                raise ValueError(f"{self.name}: output {k} must be float64 contiguous of size {self.osz[k]}")
            self.res[k] = <double*> cnp.PyArray_DATA(a)
        if self.f(self.arg, self.res, self.iw, self.w, 0) != 0:
            raise RuntimeError(f"{self.name} returned an error status")


def call_raw(uintptr_t address, list args, list outs, Py_ssize_t sz_iw, Py_ssize_t sz_w):
    """Call a generated function whose sizes vary per call (the simulator's run).

    ``args`` and ``outs`` are lists of C-contiguous float64 arrays (the caller checked their
    sizes against the function's own layout); work arrays of the given sizes are allocated for
    the call and freed after it. The GIL is released during the call. Returns the status code.
    """
    cdef cfun_t f = <cfun_t> address
    cdef Py_ssize_t k, n_in = len(args), n_out = len(outs)
    cdef cnp.ndarray a
    cdef const double** arg = <const double**> malloc(sizeof(double*) * max(n_in, 1))
    cdef double** res = <double**> malloc(sizeof(double*) * max(n_out, 1))
    cdef long long* iw = <long long*> malloc(sizeof(long long) * max(sz_iw, 1))
    cdef double* w = <double*> malloc(sizeof(double) * max(sz_w, 1))
    cdef int status
    if not arg or not res or not iw or not w:
        free(arg); free(res); free(iw); free(w)
        raise MemoryError("work arrays for a simulation run")
    try:
        for k in range(n_in):
            a = args[k]
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError(f"argument {k} must be a C-contiguous float64 array")
            arg[k] = <const double*> cnp.PyArray_DATA(a)
        for k in range(n_out):
            a = outs[k]
            if a.dtype != np.float64 or not a.flags.c_contiguous or not a.flags.writeable:
                raise ValueError(f"output {k} must be a writeable C-contiguous float64 array")
            res[k] = <double*> cnp.PyArray_DATA(a)
        with nogil:
            status = f(arg, res, iw, w, 0)
    finally:
        free(arg); free(res); free(iw); free(w)
    return status
