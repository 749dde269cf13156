"""Every numerical tolerance of the package, in one documented place."""

#: |K r| / (max row sum of |K| * max |r|) above which a geometric rigid
#: motion is said not to be in the null space of K (rounding gives ~1e-15).
NULL_SPACE_RTOL = 1e-9

#: An elastic eigenvalue below ZERO_EIG_RTOL * max(diag K / diag M) counts as
#: a zero-energy motion (a mechanism or a second piece). Rigid modes of a
#: healthy mesh come out near 1e-14 of that scale; the lowest elastic mode of
#: the coarse horse near 1e-6.
ZERO_EIG_RTOL = 1e-10

#: The Lanczos shift is sigma = -SHIFT_FRACTION * (an upper bound of the
#: lowest elastic eigenvalue): K - sigma M is positive definite and the
#: wanted modes lie close to the shift.
SHIFT_FRACTION = 0.1
