"""Every numerical tolerance of the package, in one documented place."""

#: |K r| / (max row sum of |K| * max |r|) above which a geometric rigid
#: motion is said not to be in the null space of K (rounding gives ~1e-15).
NULL_SPACE_RTOL = 1e-9

#: An elastic eigenvalue below ZERO_EIG_RTOL * max(diag K / diag M) counts as
#: a zero-energy motion (a mechanism or a second piece). Exact zero modes come
#: out near 1e-16 of that scale (rounding); the lowest elastic mode of the
#: coarse horse near 1e-6, and a body of two blocks joined by a region 1e8
#: times softer has genuine modes at 7.7e-11 (tests/test_stress.py), which a
#: threshold of 1e-10 wrongly called mechanisms.
ZERO_EIG_RTOL = 1e-12

#: The Lanczos shift is sigma = -SHIFT_FRACTION * (an upper bound of the
#: lowest elastic eigenvalue): K - sigma M is positive definite and the
#: wanted modes lie close to the shift.
SHIFT_FRACTION = 0.1

#: Models with at most this many free DOFs are solved with dense LAPACK eigh
#: (ARPACK needs k well below the dimension).
DENSE_MAX_DOFS = 100

#: Default bound of max |g - g_pl| / |peak| for the piecewise-linear
#: interpolant of a smooth pulse (`modalsuper.loads`); the response is exact
#: for the interpolant, whose impulse is made exact.
PL_MAX_ERROR = 1e-6

#: Accuracy the response kernels are tested to: error / amplitude scale
#: (`tests/naive.amplitude_scale`) against a 100-digit mpmath evaluation.
KERNEL_RTOL = 1e-13

#: Uniform fast path (rotation recurrence re-anchored every 1024 samples)
#: against the general kernel, relative to the largest |value| of the record.
FAST_PATH_RTOL = 1e-12

#: A scene skips an elastic mode whose estimated peak contribution to every
#: sensor is at most SKIP_RTOL times the largest mode's (see modalsuper.workflows.run).
SKIP_RTOL = 1e-12

#: Conservation balance (`modalsuper.conservation.balance`): after the pulse
#: the energy may drift from its end-of-pulse value by at most
#: BALANCE_ENERGY_RTOL of the energy scale (both routes: modal coordinates
#: and reconstructed nodal fields).
BALANCE_ENERGY_RTOL = 1e-12

#: Momentum change minus applied impulse (and angular momentum change minus
#: the moment of the impulse), in the directions the body is free to move,
#: relative to the momentum (angular momentum) scale of the balance.
BALANCE_MOMENTUM_RTOL = 1e-12

#: Energy at t = 0 plus the work of the load (Gauss-Legendre quadrature of
#: F . v g) minus the energy at the end of the pulse, over the energy scale.
BALANCE_WORK_RTOL = 1e-12

#: Largest difference of the modal and nodal routes, each quantity over its scale.
BALANCE_ROUTE_RTOL = 1e-12

#: The eigen-solver reports progress every this many shift-invert solves.
PROGRESS_EVERY_SOLVES = 100

#: M-orthonormalisation in ModalBasis: one Gram-Schmidt + Cholesky QR pass is
#: enough when the input is M-orthonormal (and M-orthogonal to H0) to this
#: level; otherwise a second pass (the error after a pass is about eps times
#: the condition of the Gram matrix).
ORTHO_ONE_PASS = 1e-8

#: ModalBasis.compute(method="auto") uses the block Lanczos of
#: modalsuper.modal.lanczos from this many free unknowns on (ARPACK below and as
#: fallback). With PARDISO on one core, blocks of 8, it was faster at every
#: size measured (block against ARPACK): 50 modes at 1.9k DOFs 0.19 / 0.35 s;
#: 100 modes at 10.7k 2.4 / 3.0 s, 26k horse 2.2 / 4.0 s, 35k horse 3.1 /
#: 6.1 s, 101k horse 15.1 / 31.2 s.
BLOCK_LANCZOS_MIN_DOFS = 1_500

#: ... and only for at most this fraction of them as modes: the block method's
#: basis grows faster than ARPACK's, and for many modes of a small model its
#: orthogonalisation costs more than the solves save. Measured, one core
#: (ARPACK against block): 1 575 DOFs, 80 modes 0.22 / 0.27 s, 320 modes
#: 1.6 / 4.0 s; 10 725 DOFs, 100 modes 2.5 / 1.6 s, 400 modes 16.9 / 13.2 s,
#: 1 000 modes 114 / 198 s.
BLOCK_LANCZOS_MAX_FRACTION = 0.04

#: Block size of that solver. On the P2 horse, 100 modes, one core: at 92k
#: DOFs b = 8, 12, 16, 24, 32 need 312, 360, 416, 504, 608 right-hand sides
#: at about the same solve time, while the orthogonalisation (which reads the
#: whole basis) and the first touch of its memory grow with the dimension.
#: At 101k DOFs, two runs each: b = 8 took 14.8-15.6 s in all, the
#: orthogonalisation 22.7-22.9 % of it; b = 10 15.1-16.3 s, 24.7-24.9 %.
BLOCK_LANCZOS_SIZE = 8

#: Its convergence test: every wanted Ritz pair has ||OP y - theta y||_M / theta below this.
BLOCK_LANCZOS_RTOL = 1e-12

#: SLEPc's relative residual tolerance for ``solver="slepc"`` (`modalsuper.modal.slepc`;
#: SLEPc's own default is 1e-8), the block Lanczos one; and its restart limit.
SLEPC_RTOL = 1e-12
SLEPC_MAX_IT = 500

# Block Lanczos internals (modalsuper.modal.lanczos).

#: The Ritz pairs are checked after every block once the basis is large
#: enough, except right after a check that found the worst residual above
#: this multiple of `tol` (convergence there was about tenfold per block, so
#: the skipped check could not have passed).
SKIP_CHECK_ABOVE = 1e4

#: Cholesky QR repeats itself when the Gram matrix of the block is worse
#: conditioned than this (one pass then leaves more than ~1e-14 of
#: M-orthonormality error). Lanczos blocks on the horse: 2 to 1.6e3.
CHOLQR_ONE_PASS_COND = 1e2

#: A column gets a second full pass when the part the first full pass
#: removed is larger than this fraction of what remains (M-norms).
REPEAT_PASS_RATIO = 1.0

#: The block Lanczos re-orthogonalises a tentative block (Qt) one solve after
#: its M-product served as a right-hand side. When the full pass changed it
#: by at most this much (M-norm of the removed part), ``M Qt`` stands for the
#: product with the final block: the difference enters only through products
#: with vectors already M-orthogonal to the basis, i.e. at this times the
#: loss of orthogonality (~1e-13 on the horse), and the final block's M-norm
#: differs from 1 by its square.
TENTATIVE_MASS_REUSE = 1e-8

#: Past this loss of orthogonality of a tentative block the block Lanczos
#: stops pairing blocks (it drops the pair's second block and goes on one
#: block at a time): OP Qt would give the next block's relation only through
#: a cancellation. Measured: 3e-13 on the horse; on a test pencil with a
#: cluster 1e4 below the rest it grows 3-30 fold per pair (5e-11 to 6e-5 in 8 pairs).
PAIR_LOSS_LIMIT = 1e-6

# -- contact (modalsuper.contact) ---------------------------------------------------------

#: Complementarity tolerance of the contact LCP, relative to the largest
#: free gap |b| (for w) and the largest force (for lam).
LCP_RTOL = 1e-12

#: Pivoting passes of the block principal pivoting before the NNLS fallback.
LCP_MAX_ITER = 200

#: The a-priori stability number of the modal contact step (spectral radius of
#: ``D^-1 Wc diag(alpha) Wc^T``) must stay below this; the solver halves the
#: step until it does. A prototype stayed within 5e-4 of energy below ~0.3.
CONTACT_STABILITY_LIMIT = 0.3

#: Modes kept dynamic in the contact step satisfy ``omega h <=`` this; faster
#: ones enter through the residual flexibility (quasi-static).
CONTACT_OMEGA_H_MAX = 1.0

#: Default contact step: the contact-time estimate divided by this.
CONTACT_STEPS_PER_ESTIMATE = 400

#: A contact whose work (energy after / before - 1, exact modal energies) exceeds this
#: is solved again with the step halved (default step only), at most
#: `CONTACT_WORK_REFINE` times; a rigid frictionless wall does no work (issue 14).
CONTACT_WORK_TARGET = 1e-5
CONTACT_WORK_REFINE = 2

#: The residual flexibility R must be positive semi-definite: eigenvalues
#: below -this * max eigenvalue are an error; smaller negative ones (rounding
#: of the subtraction G - Phi Omega^-2 Phi^T) are set to zero.
RESIDUAL_PSD_RTOL = 1e-8

#: A node penetrates when its gap is below -this * (speed * contact-time
#: estimate); candidates are widened when a non-candidate boundary node does.
PENETRATION_RTOL = 1e-6

# -- floating frame (modalsuper.floating) ---------------------------------------------------

#: The inertia tensor must be symmetric: max |J - J^T| at most this times max |J|
#: (it is then symmetrised). Tensors from an FE mass matrix are symmetric to rounding.
INERTIA_SYMMETRY_RTOL = 1e-10

#: Principal moments closer than this times the largest one are taken as equal
#: (their mean): a symmetric top given in a rotated frame has eigenvalues that
#: differ by rounding (~1e-16), and the symmetric-top solution is the exact one.
#: Merging moments that differ by delta changes the rates by about delta, i.e.
#: 6e-10 rad after 100 turns at this value.
INERTIA_EQUAL_RTOL = 1e-12

#: An inertia tensor violates the triangle inequality I_3 <= I_1 + I_2 (no mass
#: distribution has it) when I_3 exceeds I_1 + I_2 by more than this times I_3;
#: a flat body has equality, up to rounding.
INERTIA_TRIANGLE_RTOL = 1e-10

#: The initial orientation must be a rotation: max |R0^T R0 - I| at most this
#: and det R0 > 0; it is then replaced by its nearest rotation (polar factor).
ROTATION_ORTHO_TOL = 1e-9

#: Jacobi elliptic functions (`modalsuper.floating.elliptic`): below this
#: complementary parameter m1 = 1 - m, descending Landen steps (each maps the
#: complementary modulus k' to 2 sqrt(k') / (1 + k')) come before
#: `scipy.special.ellipj`. Measured against mpmath: ellipj alone has 2.5e-10
#: (m1 = 1e-8) to 5.5e-7 (m1 = 1e-16) relative errors in cn and dn; with the
#: steps at 0.5, about K eps at every m1 (the steps with small k' double the cn,
#: dn error: 2e-15 at m1 = 1e-16, 1.3e-14 at m1 = 1e-200 where K = 232).
JACOBI_LANDEN_M1 = 0.5

# -- moved from the stages' modules (each re-exports its names) -----------------------

# modalsuper/spectra/lines.py
#: A mode above the Nyquist frequency whose line amplitude exceeds this
#: fraction of the channel's largest line raises an `AliasWarning`.
DEFAULT_ALIAS_RTOL = 1e-3

# modalsuper/spectra/peaks.py
#: Default relative prominence of a spectral peak (fraction of the largest
#: amplitude in the searched band), `find_peaks_spectrum` and `identify`.
DEFAULT_PROMINENCE = 0.05

# modalsuper/fem/model.py
#: A P2 cell counts as straight when every edge node is within
#: ``STRAIGHT_EDGE_RTOL * (longest edge)`` of its edge midpoint.
STRAIGHT_EDGE_RTOL = 1e-12

# modalsuper/fem/model.py
#: Poisson ratios above this trigger a `LockingWarning`.
LOCKING_NU = 0.45

# modalsuper/response/direct.py
#: Central difference: dt may be at most CD_SAFETY * 2 / omega_est.
CD_SAFETY = 0.98

# modalsuper/response/direct.py
#: A nodal initial field of a constrained model must be representable as T q
#: to this relative accuracy (max |T q - u| / max |u|).
REPRESENT_RTOL = 1e-10

# modalsuper/geometry/validate.py
#: A cell is degenerate when 6·|V| / l_max³ (1/√2 for a regular tetrahedron,
#: after scaling by √2 · 6 / 6) falls below this value.
DEGENERATE_QUALITY = 1e-8

# modalsuper/geometry/locate.py
#: A point belongs to a cell when its smallest barycentric coordinate there is
#: >= -LOCATE_TOL (dimensionless; a point about LOCATE_TOL * cell height
#: outside a boundary face still counts as inside the body).
LOCATE_TOL = 1e-10

# modalsuper/geometry/locate.py
#: Newton on the isoparametric map stops when the full step is at most
#: NEWTON_TOL in every reference coordinate (dimensionless); the final step is
#: applied, so xi is then accurate to rounding.
NEWTON_TOL = 1e-13

# modalsuper/linalg.py
#: A matrix counts as symmetric when max |A - A^T| <= SYMMETRY_RTOL * max |A|.
SYMMETRY_RTOL = 1e-12

# modalsuper/geometry/_gmsh.py
#: A curved 10-node cell whose Jacobian ratio (`validate.p2_jacobian_min`)
#: falls below this value has its edges straightened (the same threshold as
#: gmsh's Mesh.HighOrderThresholdMin).
P2_JACOBIAN_THRESHOLD = 0.1

# modalsuper/contact/solver.py
#: Linearised rigid rotation (rad) past which further episodes are not resolved.
ROTATION_LIMIT = 0.2

# modalsuper/response/modal.py
#: Phases are reduced exactly up to this many periods (`_kernels` Cody-Waite range).
MAX_PERIODS = 2.0**33

# -- inline literals named ------------------------------------------------------------------

#: Times count as uniformly sampled when the spread of their steps is at most
#: this times the mean step (`identify`, `modal_response`'s Nyquist note, the
#: sample count of a scene's record, which also absorbs t_end * fs rounding).
UNIFORM_RTOL = 1e-9

#: `balance`: the load's participations phi^T F must equal the response's to
#: this relative accuracy (else the response belongs to another load or basis).
PARTICIPATION_RTOL = 1e-12

#: `balance`: a rigid motion counts as held by the constraint when the
#: projector on the free directions moves its unit vector by more than this.
FREE_DIRECTION_RTOL = 1e-12

#: `solve_contact`: the approach velocity must lie in H0 to this relative
#: M-norm (else it is not a free motion of the model).
H0_RESIDUAL_RTOL = 1e-8

#: `floating.recontact.wall_return`: a boundary node touches the wall when its
#: gap is below this times the body's size (also the lift-off threshold and the
#: bisection tolerance of the return time, divided by the speed bound).
RETURN_GAP_RTOL = 1e-9

#: `floating.recontact.wall_return`: most gap evaluations of one search.
RETURN_MAX_STEPS = 200_000

# modalsuper/geometry/validate.py
#: Two nodes coincide (an unmerged export, a crack) when they are at most
#: COINCIDENT_NODE_RTOL times the median vertex edge length of the mesh apart
#: (`find_coincident_nodes`, `check_body`; `load_mesh(..., merge=True)` merges
#: them). Distinct nodes of a usable mesh are a sizeable fraction of an edge
#: apart; duplicates written twice by an exporter are bit-equal or a few
#: rounding units of the coordinates apart.
COINCIDENT_NODE_RTOL = 1e-6

# modalsuper/spectra/rotating.py
#: `rotation_fourier`: harmonics of the periodic part B(t) of a torque-free
#: rotation below this fraction of the largest are dropped, and the FFT samples
#: per period are doubled until all the dropped ones are.
ROTATION_FOURIER_RTOL = 1e-12

#: `rotation_fourier`: most FFT samples per period of the body motion.
ROTATION_FOURIER_MAX_SAMPLES = 2**16

#: `rotating_line_spectrum`: a predicted line is kept when at some channel it is
#: at least this fraction of that channel's largest line.
ROTATING_LINE_RTOL = 1e-9

#: `rotating_line_spectrum`: lines closer than this times the highest frequency
#: are one line (their complex amplitudes summed); lines below it are 0 Hz.
LINE_MERGE_RTOL = 1e-9

#: `identify` with a `RotatingLineSpectrum`: a line can label a peak when its
#: amplitude is at least this fraction of the peak prominence threshold (times
#: the sensor's largest line).
LABEL_LINE_FRACTION = 0.5

# modalsuper/modal/budget.py
#: `check_eigen_budget`: at most this fraction of a model's free elastic DOFs
#: may be asked for as modes (above the dense path's `DENSE_MAX_DOFS`).
BUDGET_MAX_MODE_FRACTION = 0.5

#: `estimate_eigen`: entries of the sparse factor of K - sigma M, as this
#: times n ** (4/3) (nested dissection in 3-D; measured 10.6-14.3 with PARDISO
#: on P2 box meshes of 2 205-45 201 DOFs).
BUDGET_FILL_COEFF = 30.0

#: `estimate_eigen`: bytes per factor entry (an 8-byte value and its index).
BUDGET_BYTES_PER_FACTOR_ENTRY = 16.0

#: `check_eigen_budget`: an eigen-solve may use at most this fraction of the
#: memory the machine reports available.
BUDGET_MEMORY_FRACTION = 0.8

# modalsuper/floating/coupled.py
#: `floating_response(..., frame="floating")`: the decoupled closed form is
#: kept while `decoupling_error` estimates its relative error in the angular
#: velocity at most this; above it the coupled FFRF model is used (with a note).
FLOATING_OMEGA_RTOL = 1e-3

#: `coupled_response`: the DOP853 relative tolerances accepted (below the
#: lower one the step control works against rounding; above the upper one the
#: dense output is too coarse to be a model of the body).
COUPLED_RTOL_MIN = 1e-13
COUPLED_RTOL_MAX = 1e-3

# -- cache (modalsuper.cache) ---------------------------------------------------------------

#: An orphan ``*.tmp`` file in a cache folder (a killed writer's) is removed when a cache
#: folder is opened and the file is older than this many seconds (one day): a live
#: writer's temporary file is always much younger.
CACHE_TMP_MAX_AGE_S = 86_400.0

# -- motion (modalsuper.workflows.animate) ---------------------------------------------------

#: `lowest_excited_mode`: an elastic mode counts as excited when its energy after the load
#: is at least this fraction of the largest modal energy (its period sets the frames).
MOTION_EXCITED_RTOL = 1e-2

# -- arithmetic bounds (modalsuper.conservation.rounding) -----------------------------------

#: Safety factor of the probabilistic rounding bound ``sqrt(k) eps`` of a sum of k terms
#: (Higham & Mary 2019) in the a-posteriori bounds of `balance`; the worst-case bound is
#: ``k eps``. Measured on the false alarms of issue 16 (tests/test_balance_tolerance.py:
#: t = 1e6 and 1e8 s, a 1e-4 m plate, a sliver cell), the nodal energy errors were 4 949,
#: 458, 256 and 255 times below the nodal bound with this factor (the bound sums worst-case
#: magnitudes per DOF); the modal route's tolerance stays 1.01e-12.
ROUNDING_SAFETY = 4.0

#: `floating.tumbling`: a contact whose linear theory differs from the floating
#: frame at the hand-over by more than this (position relative to the body's
#: size, or energy relative) is reported in the notes and logged as a warning.
HANDOVER_RTOL = 1e-3

#: `workflows.motion.load_then_floating(frame="floating")`: a body whose rigid rotation moves
#: its farthest node at most this fraction of the fastest node's speed at the end of the load
#: does not rotate (an axial pulse through the centre of mass: the spin is rounding). It keeps
#: the decoupled floating frame (the linear theory's rigid motion to rounding); the automatic
#: switch's estimate is relative to a vanishing angular momentum there.
FLOATING_SPIN_RTOL = 1e-9

#: `floating.tumbling`: a contact whose work exceeds this share of the energy
#: (a rigid frictionless wall does none) is reported in the notes and logged.
CONTACT_WORK_RTOL = 1e-4
