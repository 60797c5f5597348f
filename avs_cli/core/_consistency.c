/* The tracker's quick loss check in C (avs_cli.core.recovery._surely_consistent, issue 11).
 *
 * surely(previous, points, held, limit_px, guard_px, min_spread) -> bool
 *
 *   previous, points  bytes-like, P x 2 float64 (column, row) [px]: the held points at k-1 and k
 *   held              bytes-like, P bytes, nonzero where the template is held at k
 *
 * True when every held point lies more than ``guard_px`` within ``limit_px`` of where the
 * similarity fitted to the other held points puts it, each fit well posed (the others spread
 * over more than ``min_spread`` of their squared size): then the exact check (numpy, per point a
 * least squares) surely finds no jump. False leaves the decision to the exact check. The same
 * closed form, sums and order of operations as the Python function; only the hypotenuse may
 * round differently (libm's against CPython's, within an ulp), far inside the guard band, and
 * only the decision leaves either function, so the tracker's results are the same with both.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

/* the fewest held points the exact check keeps: with these or fewer it drops nothing */
#define MIN_AFFINE_POINTS 3

static PyObject *surely(PyObject *self, PyObject *args)
{
    Py_buffer previous, points, held;
    double limit_px, guard_px, min_spread;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*y*y*ddd", &previous, &points, &held, &limit_px, &guard_px, &min_spread))
        return NULL;
    PyObject *result = NULL;
    const Py_ssize_t count = held.len;
    if (previous.len != count * 2 * (Py_ssize_t)sizeof(double) || points.len != previous.len) {
        PyErr_SetString(PyExc_ValueError, "_consistency.surely: previous and points must be P x 2 float64, held P bytes");
        goto done;
    }
    const double *xs = previous.buf, *ys = points.buf;
    const uint8_t *h = held.buf;
    Py_ssize_t kept = 0;
    double sx0 = 0.0, sx1 = 0.0, sy0 = 0.0, sy1 = 0.0, sxx_all = 0.0, sxy_all = 0.0, scr_all = 0.0, size_all = 0.0;
    for (Py_ssize_t i = 0; i < count; i++) {
        if (!h[i])
            continue;
        const double x0 = xs[2 * i], x1 = xs[2 * i + 1], y0 = ys[2 * i], y1 = ys[2 * i + 1];
        kept++;
        sx0 += x0;
        sx1 += x1;
        sy0 += y0;
        sy1 += y1;
        sxx_all += x0 * x0 + x1 * x1;
        sxy_all += x0 * y0 + x1 * y1;
        scr_all += x0 * y1 - x1 * y0;
        size_all += ((x0 * x0 + x1 * x1) + y0 * y0) + y1 * y1;
    }
    int sure = 1;
    if (kept > MIN_AFFINE_POINTS) {
        const double n = (double)(kept - 1), bound = limit_px - guard_px;
        for (Py_ssize_t i = 0; i < count && sure; i++) {
            if (!h[i])
                continue;
            const double x0 = xs[2 * i], x1 = xs[2 * i + 1], y0 = ys[2 * i], y1 = ys[2 * i + 1];
            const double mx0 = (sx0 - x0) / n, mx1 = (sx1 - x1) / n, my0 = (sy0 - y0) / n, my1 = (sy1 - y1) / n;
            const double sxx = (sxx_all - (x0 * x0 + x1 * x1)) - n * (mx0 * mx0 + mx1 * mx1);
            const double sdot = (sxy_all - (x0 * y0 + x1 * y1)) - n * (mx0 * my0 + mx1 * my1);
            const double scross = (scr_all - (x0 * y1 - x1 * y0)) - n * (mx0 * my1 - mx1 * my0);
            const double size = size_all - (((x0 * x0 + x1 * x1) + y0 * y0) + y1 * y1);
            if (!(sxx > min_spread * size)) {
                sure = 0;
                break;
            }
            const double a = sdot / sxx, b = scross / sxx, d0 = x0 - mx0, d1 = x1 - mx1;
            const double residual = hypot(y0 - ((a * d0 - b * d1) + my0), y1 - ((b * d0 + a * d1) + my1));
            if (!(residual < bound))
                sure = 0;
        }
    }
    result = PyBool_FromLong(sure);
done:
    PyBuffer_Release(&previous);
    PyBuffer_Release(&points);
    PyBuffer_Release(&held);
    return result;
}

static PyMethodDef methods[] = {
    {"surely", surely, METH_VARARGS,
     "surely(previous, points, held, limit_px, guard_px, min_spread) -> bool: the quick loss check of "
     "avs_cli.core.recovery (see the C source)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_consistency", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__consistency(void)
{
    return PyModule_Create(&module);
}
