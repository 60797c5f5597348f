/* The tracker's exact minimum-SAD search in C (avs_cli.core.tracker, the paper's §4.1).
 *
 * best(image, cols, templates, side, windows) -> list of (col, row, sad, left, right, up, down)
 *
 *   image      bytes-like, the 2-D uint8 grey image, row-major, ``cols`` columns
 *   templates  bytes-like, P templates of side x side uint8, row-major, one after another
 *   windows    sequence of P items, each None (no window) or (col_lo, row_lo, col_hi, row_hi):
 *              the inclusive range of template centres to try, already clipped so that every
 *              template placed there lies inside the image
 *
 * For each template p it computes, in integer arithmetic, the SAD at every candidate centre of
 * its window,
 *
 *     SAD(u, v) = sum_{r, c < T} | I[v - h + r, u - h + c] - template_p[r, c] |,   h = T / 2,
 *
 * and returns the first minimum in row-major order (smallest row offset, then column offset)
 * as offsets (col, row) from the window's low corner, its SAD, and the SAD of its four
 * neighbours on the surface (left, right, up, down; -1 where the neighbour is outside the
 * window), which is all the parabola refinement reads. None for a template without a window.
 * Exactly the numbers of the numpy path (tracker.sad_surfaces + tracker._best): the SAD is an
 * integer sum, the same in any order.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#define AVS_SSE2 1
#endif

/* The SAD of one placement, plain C: any side, any position. */
static uint32_t sad_plain(const uint8_t *row, Py_ssize_t cols, const uint8_t *tmpl, int side)
{
    uint32_t total = 0;
    for (int r = 0; r < side; r++, row += cols, tmpl += side)
        for (int c = 0; c < side; c++) {
            int d = (int)row[c] - (int)tmpl[c];
            total += (uint32_t)(d < 0 ? -d : d);
        }
    return total;
}

#ifdef AVS_SSE2
/* The SAD of one placement with SSE2 psadbw, for 16 < side <= 32: each row is two 16-byte
 * loads, the second masked to the row's last side - 16 bytes, against the template rows padded
 * with zeros to 32 bytes (``padded``), so the bytes past the row add |0 - 0| = 0. It reads up
 * to 32 - side bytes past each row: the caller uses it only where they lie inside the image. */
static uint32_t sad_sse2(const uint8_t *row, Py_ssize_t cols, const uint8_t *padded, __m128i mask, int side)
{
    __m128i total = _mm_setzero_si128();
    for (int r = 0; r < side; r++, row += cols, padded += 32) {
        __m128i a = _mm_loadu_si128((const __m128i *)row);
        __m128i b = _mm_and_si128(_mm_loadu_si128((const __m128i *)(row + 16)), mask);
        total = _mm_add_epi64(total, _mm_sad_epu8(a, _mm_loadu_si128((const __m128i *)padded)));
        total = _mm_add_epi64(total, _mm_sad_epu8(b, _mm_loadu_si128((const __m128i *)(padded + 16))));
    }
    return (uint32_t)(_mm_cvtsi128_si32(total) + _mm_cvtsi128_si32(_mm_srli_si128(total, 8)));
}
#endif

static PyObject *best(PyObject *self, PyObject *args)
{
    Py_buffer image, templates;
    Py_ssize_t cols;
    int side;
    PyObject *windows;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*ny*iO", &image, &cols, &templates, &side, &windows))
        return NULL;
    PyObject *result = NULL, *seq = NULL;
    uint32_t *surface = NULL;
    const Py_ssize_t area = (Py_ssize_t)side * side;
    if (side < 1 || cols < side || image.len % cols != 0 || templates.len % area != 0) {
        PyErr_SetString(PyExc_ValueError, "_sad.best: image or templates do not match cols/side");
        goto done;
    }
    const Py_ssize_t rows = image.len / cols, count = templates.len / area;
    const int half = side / 2;
#ifdef AVS_SSE2
    /* the template's rows padded to 32 bytes (at most 32 rows are used), and the mask of the
     * second load: its first side - 16 bytes */
    uint8_t padded[32 * 32];
    uint8_t mask_bytes[16] = {0};
    for (int c = 16; c < side && c < 32; c++)
        mask_bytes[c - 16] = 0xFF;
    const __m128i mask = _mm_loadu_si128((const __m128i *)mask_bytes);
#endif
    seq = PySequence_Fast(windows, "_sad.best: windows must be a sequence");
    if (seq == NULL)
        goto done;
    if (PySequence_Fast_GET_SIZE(seq) != count) {
        PyErr_SetString(PyExc_ValueError, "_sad.best: one window per template");
        goto done;
    }
    result = PyList_New(count);
    if (result == NULL)
        goto done;
    for (Py_ssize_t p = 0; p < count; p++) {
        PyObject *window = PySequence_Fast_GET_ITEM(seq, p), *item;
        if (window == Py_None) {
            Py_INCREF(Py_None);
            PyList_SET_ITEM(result, p, Py_None);
            continue;
        }
        Py_ssize_t col_lo, row_lo, col_hi, row_hi;
        if (!PyArg_ParseTuple(window, "nnnn", &col_lo, &row_lo, &col_hi, &row_hi))
            goto fail;
        if (col_lo > col_hi || row_lo > row_hi || col_lo < half || row_lo < half
            || col_hi + half >= cols || row_hi + half >= rows) {
            PyErr_SetString(PyExc_ValueError, "_sad.best: a window leaves the image");
            goto fail;
        }
        const Py_ssize_t n_cols = col_hi - col_lo + 1, n_rows = row_hi - row_lo + 1;
        PyMem_Free(surface);
        surface = PyMem_Malloc((size_t)(n_cols * n_rows) * sizeof(uint32_t));
        if (surface == NULL) {
            PyErr_NoMemory();
            goto fail;
        }
        const uint8_t *tmpl = (const uint8_t *)templates.buf + p * area;
        const uint8_t *pixels = image.buf;
#ifdef AVS_SSE2
        const int wide = side > 16 && side <= 32;
        if (wide) {
            memset(padded, 0, sizeof(padded));
            for (int r = 0; r < side; r++)
                memcpy(padded + 32 * r, tmpl + r * side, (size_t)side);
        }
#endif
        Py_ssize_t best_row = 0, best_col = 0;
        uint32_t least = UINT32_MAX;
        for (Py_ssize_t dy = 0; dy < n_rows; dy++) {
            for (Py_ssize_t dx = 0; dx < n_cols; dx++) {
                const Py_ssize_t top = row_lo + dy - half, left_px = col_lo + dx - half;
                const uint8_t *corner = pixels + top * cols + left_px;
                uint32_t s;
#ifdef AVS_SSE2
                if (wide && (top + side - 1) * cols + left_px + 32 <= image.len)
                    s = sad_sse2(corner, cols, padded, mask, side);
                else
#endif
                    s = sad_plain(corner, cols, tmpl, side);
                surface[dy * n_cols + dx] = s;
                if (s < least) {
                    least = s;
                    best_row = dy;
                    best_col = dx;
                }
            }
        }
        const Py_ssize_t at = best_row * n_cols + best_col;
        long left = best_col > 0 ? (long)surface[at - 1] : -1;
        long right = best_col < n_cols - 1 ? (long)surface[at + 1] : -1;
        long up = best_row > 0 ? (long)surface[at - n_cols] : -1;
        long down = best_row < n_rows - 1 ? (long)surface[at + n_cols] : -1;
        item = Py_BuildValue("(nnkllll)", best_col, best_row, (unsigned long)least, left, right, up, down);
        if (item == NULL)
            goto fail;
        PyList_SET_ITEM(result, p, item);
    }
    goto done;
fail:
    Py_CLEAR(result);
done:
    PyMem_Free(surface);
    Py_XDECREF(seq);
    PyBuffer_Release(&image);
    PyBuffer_Release(&templates);
    return result;
}

static PyMethodDef methods[] = {
    {"best", best, METH_VARARGS,
     "best(image, cols, templates, side, windows) -> per template (col, row, sad, left, right, up, "
     "down) or None: the exact minimum-SAD search of avs_cli.core.tracker (see the C source)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_sad", NULL, -1, methods};

PyMODINIT_FUNC PyInit__sad(void)
{
    return PyModule_Create(&module);
}
