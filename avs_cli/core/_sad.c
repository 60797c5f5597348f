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
 * For each template p it finds, in integer arithmetic, the minimum over the candidate centres of
 * its window of
 *
 *     SAD(u, v) = sum_{r, c < T} | I[v - h + r, u - h + c] - template_p[r, c] |,   h = T / 2,
 *
 * summing a candidate's rows only while they stay within the best SAD so far (partial
 * distortion elimination: the same minimum, about half the work on the paper's images),
 * and returns the first minimum in row-major order (smallest row offset, then column offset)
 * as offsets (col, row) from the window's low corner, its SAD, and the SAD of its four
 * neighbours on the surface (left, right, up, down; -1 where the neighbour is outside the
 * window; computed again rather than the surface kept), which is all the parabola refinement
 * reads. None for a template without a window. Exactly the numbers of the numpy path
 * (tracker._minima): the SAD is an integer sum, the same in any order.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#define AVS_SSE2 1
#endif

/* The SAD of one placement, plain C: any side, any position. Rows stop once the partial sum
 * exceeds ``bound``: then UINT32_MAX, which is more than any SAD (255 x side x side). */
static uint32_t sad_plain(const uint8_t *row, Py_ssize_t cols, const uint8_t *tmpl, int side, uint32_t bound)
{
    uint32_t total = 0;
    for (int r = 0; r < side; r++, row += cols, tmpl += side) {
        for (int c = 0; c < side; c++) {
            int d = (int)row[c] - (int)tmpl[c];
            total += (uint32_t)(d < 0 ? -d : d);
        }
        if (total > bound)
            return UINT32_MAX;
    }
    return total;
}

#ifdef AVS_SSE2
/* The SAD of one placement with SSE2 psadbw, for 16 < side <= 32: each row is two 16-byte
 * loads, the second masked to the row's last side - 16 bytes, against the template rows padded
 * with zeros to 32 bytes (``padded``), so the bytes past the row add |0 - 0| = 0. It reads up
 * to 32 - side bytes past each row: the caller uses it only where they lie inside the image.
 * After each row it stops once the partial sum exceeds ``bound`` (then UINT32_MAX, as sad_plain). */
static uint32_t sad_sse2(const uint8_t *row, Py_ssize_t cols, const uint8_t *padded, __m128i mask, int side,
                         uint32_t bound)
{
    __m128i total = _mm_setzero_si128();
    for (int r = 0; r < side; r++, row += cols, padded += 32) {
        __m128i a = _mm_loadu_si128((const __m128i *)row);
        __m128i b = _mm_and_si128(_mm_loadu_si128((const __m128i *)(row + 16)), mask);
        total = _mm_add_epi64(total, _mm_sad_epu8(a, _mm_loadu_si128((const __m128i *)padded)));
        total = _mm_add_epi64(total, _mm_sad_epu8(b, _mm_loadu_si128((const __m128i *)(padded + 16))));
        if ((uint32_t)(_mm_cvtsi128_si32(total) + _mm_cvtsi128_si32(_mm_srli_si128(total, 8))) > bound)
            return UINT32_MAX;
    }
    return (uint32_t)(_mm_cvtsi128_si32(total) + _mm_cvtsi128_si32(_mm_srli_si128(total, 8)));
}
#endif

/* One template's search: the image, the template and, for the SSE2 rows, its padded copy. */
typedef struct {
    const uint8_t *pixels;
    Py_ssize_t len, cols;
    const uint8_t *tmpl;
    int side, half;
#ifdef AVS_SSE2
    int wide; /* 16 < side <= 32: the SSE2 rows */
    uint8_t padded[32 * 32]; /* the template's rows padded with zeros to 32 bytes */
    __m128i mask;            /* the second load's first side - 16 bytes */
#endif
} Search;

/* The SAD of the template centred at (col, row), a centre whose placement lies in the image, or
 * UINT32_MAX where it exceeds ``bound`` (UINT32_MAX: always the SAD). */
static uint32_t sad_at(const Search *s, Py_ssize_t col, Py_ssize_t row, uint32_t bound)
{
    const Py_ssize_t top = row - s->half, left = col - s->half;
    const uint8_t *corner = s->pixels + top * s->cols + left;
#ifdef AVS_SSE2
    if (s->wide && (top + s->side - 1) * s->cols + left + 32 <= s->len)
        return sad_sse2(corner, s->cols, s->padded, s->mask, s->side, bound);
#endif
    return sad_plain(corner, s->cols, s->tmpl, s->side, bound);
}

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
    const Py_ssize_t area = (Py_ssize_t)side * side;
    if (side < 1 || cols < side || image.len % cols != 0 || templates.len % area != 0) {
        PyErr_SetString(PyExc_ValueError, "_sad.best: image or templates do not match cols/side");
        goto done;
    }
    const Py_ssize_t rows = image.len / cols, count = templates.len / area;
    Search search = {.pixels = image.buf, .len = image.len, .cols = cols, .side = side, .half = side / 2};
#ifdef AVS_SSE2
    search.wide = side > 16 && side <= 32;
    uint8_t mask_bytes[16] = {0};
    for (int c = 16; c < side && c < 32; c++)
        mask_bytes[c - 16] = 0xFF;
    search.mask = _mm_loadu_si128((const __m128i *)mask_bytes);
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
        if (col_lo > col_hi || row_lo > row_hi || col_lo < search.half || row_lo < search.half
            || col_hi + search.half >= cols || row_hi + search.half >= rows) {
            PyErr_SetString(PyExc_ValueError, "_sad.best: a window leaves the image");
            goto fail;
        }
        search.tmpl = (const uint8_t *)templates.buf + p * area;
#ifdef AVS_SSE2
        if (search.wide) {
            memset(search.padded, 0, sizeof(search.padded));
            for (int r = 0; r < side; r++)
                memcpy(search.padded + 32 * r, search.tmpl + r * side, (size_t)side);
        }
#endif
        /* Partial distortion elimination, exact: a candidate whose partial sum exceeds the
         * bound is dropped, and the bound is never below the minimum (it is the SAD of some
         * candidate: first the window's middle, where the template was last, then the best so
         * far), so every candidate at the minimum is summed in full and the first of them in
         * row-major order is kept, as in the full search. */
        uint32_t bound = sad_at(&search, (col_lo + col_hi) / 2, (row_lo + row_hi) / 2, UINT32_MAX);
        Py_ssize_t best_row = row_lo, best_col = col_lo;
        uint32_t least = UINT32_MAX;
        for (Py_ssize_t row = row_lo; row <= row_hi; row++)
            for (Py_ssize_t col = col_lo; col <= col_hi; col++) {
                const uint32_t sad = sad_at(&search, col, row, bound);
                if (sad < least) {
                    least = sad;
                    bound = sad;
                    best_row = row;
                    best_col = col;
                }
            }
        /* the four neighbours on the surface, in full, again: cheaper than keeping the surface */
        long left = best_col > col_lo ? (long)sad_at(&search, best_col - 1, best_row, UINT32_MAX) : -1;
        long right = best_col < col_hi ? (long)sad_at(&search, best_col + 1, best_row, UINT32_MAX) : -1;
        long up = best_row > row_lo ? (long)sad_at(&search, best_col, best_row - 1, UINT32_MAX) : -1;
        long down = best_row < row_hi ? (long)sad_at(&search, best_col, best_row + 1, UINT32_MAX) : -1;
        item = Py_BuildValue("(nnkllll)", best_col - col_lo, best_row - row_lo, (unsigned long)least, left,
                             right, up, down);
        if (item == NULL)
            goto fail;
        PyList_SET_ITEM(result, p, item);
    }
    goto done;
fail:
    Py_CLEAR(result);
done:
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
