// The fragment layer generator's buffers, shared by its passes (fragments_*.comp/.frag and
// src/peel/fragments.rs, which sizes them).
//
// Per G-buffer pixel i (row-major over the G-buffer, guard band included):
// - counts[i]: fragments the count pass rasterised there;
// - offsets[i]: exclusive prefix sum of counts along i's row, and rows[y]: exclusive prefix sum
//   of the row totals, so pixel i = (x, y) has its fragments from offsets[i] + rows[y] on;
// - cursors[i]: fragments the store pass saw there (equal to counts[i] unless the two passes
//   rasterised differently, which the resolve treats as an incomplete pixel).
// The fragment store holds FRAGMENT_WORDS u32 per fragment, in the order the store pass's
// fragments arrived at each pixel:
// - word 0: the fragment's window depth gl_FragCoord.z (>= 0) with the sign bit set for a
//   back face; the resolve orders fragments by it, as the peel's depth test does;
// - word 1: the view depth -z_view, the value a peeled layer stores (signed by facing);
// - words 2, 3 (with normals): the octahedral normal in f32, as the peel hands it to its RG16F
//   attachment; the resolve hands it to the same format, so the conversion (rounding mode
//   included: lavapipe truncates, packHalf2x16 rounds to nearest) is the format's own.
#ifndef LAYERED_AO_FRAGMENTS_GLSL
#define LAYERED_AO_FRAGMENTS_GLSL
#ifdef FRAGMENTS_DEPTH_ONLY
#define FRAGMENT_WORDS 2u
#else
#define FRAGMENT_WORDS 4u
#endif

#define FRAGMENT_BACK_FACING 0x80000000u

#endif
