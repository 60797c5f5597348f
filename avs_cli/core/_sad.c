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
 *
 * track(image, cols, templates, side, positions, offsets, reach, subpixel, lost_score,
 *       points, scores, lost) -> None
 *
 *   positions, offsets  bytes-like, P x 2 float64 (column, row) [px]: the last positions and
 *                       the registered offsets (point minus its template's centre pixel)
 *   points, scores, lost  writable, P x 2 float64, P float64, P bytes: the outputs
 *
 * The whole of tracker.track's loop after its checks, for every template: the window of
 * centres within +-reach of round(position - offset) (half to even, as Python's round),
 * clipped to the image (none when the centre is not finite or the window misses the image),
 * the search above, the parabola vertex along each axis (tracker._parabola_vertex), the score
 * SAD / side^2 and, when it is at most lost_score, the point (corner + minimum + vertex) +
 * offset; otherwise the template is lost and keeps its position (score NaN without a window).
 * The same double operations in the same order as the Python loop, so the same bits: built
 * without fused multiply-add (setup.py), and the tests compare both paths.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <math.h>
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

/* The search of one template over its window, the inclusive range of centres (col_lo, row_lo) to
 * (col_hi, row_hi) inside the image: the first minimum in row-major order as offsets from the
 * window's low corner, its SAD and its four neighbours' (-1 outside the window). */
typedef struct {
    Py_ssize_t col, row;
    uint32_t sad;
    long left, right, up, down;
} Minimum;

static void set_template(Search *s, const uint8_t *tmpl)
{
    s->tmpl = tmpl;
#ifdef AVS_SSE2
    if (s->wide) {
        memset(s->padded, 0, sizeof(s->padded));
        for (int r = 0; r < s->side; r++)
            memcpy(s->padded + 32 * r, tmpl + r * s->side, (size_t)s->side);
    }
#endif
}

static Minimum search_window(const Search *s, Py_ssize_t col_lo, Py_ssize_t row_lo, Py_ssize_t col_hi,
                             Py_ssize_t row_hi)
{
    /* Partial distortion elimination, exact: a candidate whose partial sum exceeds the bound is
     * dropped, and the bound is never below the minimum (it is the SAD of some candidate: first
     * the window's middle, where the template was last, then the best so far), so every
     * candidate at the minimum is summed in full and the first of them in row-major order is
     * kept, as in the full search. */
    uint32_t bound = sad_at(s, (col_lo + col_hi) / 2, (row_lo + row_hi) / 2, UINT32_MAX);
    Py_ssize_t best_row = row_lo, best_col = col_lo;
    uint32_t least = UINT32_MAX;
    for (Py_ssize_t row = row_lo; row <= row_hi; row++)
        for (Py_ssize_t col = col_lo; col <= col_hi; col++) {
            const uint32_t sad = sad_at(s, col, row, bound);
            if (sad < least) {
                least = sad;
                bound = sad;
                best_row = row;
                best_col = col;
            }
        }
    /* the four neighbours on the surface, in full, again: cheaper than keeping the surface */
    Minimum m = {best_col - col_lo, best_row - row_lo, least, -1, -1, -1, -1};
    if (best_col > col_lo)
        m.left = (long)sad_at(s, best_col - 1, best_row, UINT32_MAX);
    if (best_col < col_hi)
        m.right = (long)sad_at(s, best_col + 1, best_row, UINT32_MAX);
    if (best_row > row_lo)
        m.up = (long)sad_at(s, best_col, best_row - 1, UINT32_MAX);
    if (best_row < row_hi)
        m.down = (long)sad_at(s, best_col, best_row + 1, UINT32_MAX);
    return m;
}

/* The Search of an image and templates of side ``side``, or -1 with a ValueError set. The image
 * may be narrower or lower than a template (then no window fits it: track() reports every
 * template lost, as the Python loop does). */
static int init_search(Search *s, const Py_buffer *image, Py_ssize_t cols, const Py_buffer *templates, int side,
                       const char *name, Py_ssize_t *rows, Py_ssize_t *count)
{
    const Py_ssize_t area = (Py_ssize_t)side * side;
    if (side < 1 || side > 32767 || cols < 1 || image->len % cols != 0 || templates->len % area != 0) {
        PyErr_Format(PyExc_ValueError, "_sad.%s: image or templates do not match cols/side", name);
        return -1;
    }
    *rows = image->len / cols;
    *count = templates->len / area;
    memset(s, 0, sizeof(*s));
    s->pixels = image->buf;
    s->len = image->len;
    s->cols = cols;
    s->side = side;
    s->half = side / 2;
#ifdef AVS_SSE2
    s->wide = side > 16 && side <= 32;
    uint8_t mask_bytes[16] = {0};
    for (int c = 16; c < side && c < 32; c++)
        mask_bytes[c - 16] = 0xFF;
    s->mask = _mm_loadu_si128((const __m128i *)mask_bytes);
#endif
    return 0;
}

static PyObject *best(PyObject *self, PyObject *args)
{
    Py_buffer image, templates;
    Py_ssize_t cols, rows, count;
    int side;
    PyObject *windows;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*ny*iO", &image, &cols, &templates, &side, &windows))
        return NULL;
    PyObject *result = NULL, *seq = NULL;
    Search search;
    if (init_search(&search, &image, cols, &templates, side, "best", &rows, &count) < 0)
        goto done;
    const Py_ssize_t area = (Py_ssize_t)side * side;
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
        set_template(&search, (const uint8_t *)templates.buf + p * area);
        const Minimum m = search_window(&search, col_lo, row_lo, col_hi, row_hi);
        item = Py_BuildValue("(nnkllll)", m.col, m.row, (unsigned long)m.sad, m.left, m.right, m.up, m.down);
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

/* tracker._parabola_vertex, the same double operations in the same order. */
static double parabola_vertex(long before, long at, long after)
{
    const double curvature = ((double)before - 2.0 * (double)at) + (double)after;
    if (curvature <= 0.0)
        return 0.0;
    const double v = 0.5 * (double)(before - after) / curvature;
    const double lower = -0.5 > v ? -0.5 : v; /* Python's max(v, -0.5) */
    return 0.5 < lower ? 0.5 : lower;         /* min(..., 0.5) */
}

/* The window's low or high end for a rounded centre: round half to even, as Python's round(); a
 * centre that is not finite or lies so far off that no window could meet the image gets none. */
static int centre(double v, long long *out)
{
    if (!(fabs(v) < 1e15))
        return 0;
    *out = (long long)nearbyint(v);
    return 1;
}

static PyObject *track(PyObject *self, PyObject *args)
{
    Py_buffer image, templates, positions, offsets, points, scores, lost;
    Py_ssize_t cols, rows, count;
    int side, reach, subpixel;
    double lost_score;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*ny*iy*y*ipdw*w*w*", &image, &cols, &templates, &side, &positions, &offsets,
                          &reach, &subpixel, &lost_score, &points, &scores, &lost))
        return NULL;
    PyObject *result = NULL;
    Search search;
    if (init_search(&search, &image, cols, &templates, side, "track", &rows, &count) < 0)
        goto done;
    const Py_ssize_t area = (Py_ssize_t)side * side;
    const Py_ssize_t pair = 2 * (Py_ssize_t)sizeof(double);
    if (reach < 0 || positions.len != count * pair || offsets.len != count * pair || points.len != count * pair
        || scores.len != count * (Py_ssize_t)sizeof(double) || lost.len != count) {
        PyErr_SetString(PyExc_ValueError, "_sad.track: positions, offsets and outputs must hold one entry per template");
        goto done;
    }
    const double *pos = positions.buf, *off = offsets.buf;
    double *out = points.buf, *score = scores.buf;
    uint8_t *is_lost = lost.buf;
    const long long half = search.half, col_max = cols - 1 - half, row_max = rows - 1 - half;
    for (Py_ssize_t p = 0; p < count; p++) {
        const double x = pos[2 * p], y = pos[2 * p + 1], ox = off[2 * p], oy = off[2 * p + 1];
        out[2 * p] = x;
        out[2 * p + 1] = y;
        score[p] = Py_NAN;
        is_lost[p] = 1;
        long long col, row;
        if (!centre(x - ox, &col) || !centre(y - oy, &row))
            continue;
        const long long col_lo = col - reach > half ? col - reach : half;
        const long long row_lo = row - reach > half ? row - reach : half;
        const long long col_hi = col + reach < col_max ? col + reach : col_max;
        const long long row_hi = row + reach < row_max ? row + reach : row_max;
        if (col_lo > col_hi || row_lo > row_hi)
            continue;
        set_template(&search, (const uint8_t *)templates.buf + p * area);
        const Minimum m = search_window(&search, col_lo, row_lo, col_hi, row_hi);
        double sub_col = 0.0, sub_row = 0.0;
        if (subpixel && m.sad > 0) {
            if (m.left >= 0 && m.right >= 0)
                sub_col = parabola_vertex(m.left, (long)m.sad, m.right);
            if (m.up >= 0 && m.down >= 0)
                sub_row = parabola_vertex(m.up, (long)m.sad, m.down);
        }
        score[p] = (double)m.sad / (double)area;
        if (score[p] <= lost_score) {
            is_lost[p] = 0;
            out[2 * p] = ((double)(col_lo + m.col) + sub_col) + ox;
            out[2 * p + 1] = ((double)(row_lo + m.row) + sub_row) + oy;
        }
    }
    result = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&image);
    PyBuffer_Release(&templates);
    PyBuffer_Release(&positions);
    PyBuffer_Release(&offsets);
    PyBuffer_Release(&points);
    PyBuffer_Release(&scores);
    PyBuffer_Release(&lost);
    return result;
}

static PyMethodDef methods[] = {
    {"best", best, METH_VARARGS,
     "best(image, cols, templates, side, windows) -> per template (col, row, sad, left, right, up, "
     "down) or None: the exact minimum-SAD search of avs_cli.core.tracker (see the C source)."},
    {"track", track, METH_VARARGS,
     "track(image, cols, templates, side, positions, offsets, reach, subpixel, lost_score, points, scores, "
     "lost) -> None: avs_cli.core.tracker.track's windows, search and refinement, into the three outputs."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_sad", NULL, -1, methods};

PyMODINIT_FUNC PyInit__sad(void)
{
    return PyModule_Create(&module);
}
