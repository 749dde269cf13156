"""The small bar scene several CLI and run tests start from (one builder instead of four copies).

A 1 x 0.1 x 0.1 m bar (E = 1 MPa unless given), a short force pulse at its +x end along -x, a
few modes; every value a test varies is a keyword.
"""


def bar_scene(*, mesh="bar.msh", E=1e6, nu=0.3, n_modes=4, duration=0.001, t_end=1.0,
              fs=100.0, sensors=(("tip", (1.0, 0.05, 0.05)),), body_extra=""):
    """The TOML text of the bar scene.

    Parameters
    ----------
    mesh : str
        The mesh file, relative to the scene.
    E, nu : float or str
        Material values (a string goes in as it is, e.g. ``"nan"``).
    n_modes : int
    duration, t_end, fs : float
        The pulse's duration, the record's end (s) and the sampling rate (Hz).
    sensors : sequence of (name, (x, y, z))
        The ``[[sensors]]`` tables; empty for none.
    body_extra : str
        Lines added to ``[body]`` (e.g. ``"merge_nodes = true"``).
    """
    text = (f'[body]\nmesh = "{mesh}"\n{body_extra}\n'
            f"[material]\nE = {E}\nnu = {nu}\nrho = 1000.0\n"
            f"[modes]\nn_modes = {n_modes}\n"
            '[load]\nkind = "force"\npoint = [1.0, 0.05, 0.05]\ndirection = [-1.0, 0.0, 0.0]\n'
            f"impulse = 1.0\nduration = {duration}\n"
            f"[time]\nt_end = {t_end}\nfs = {fs}\n")
    for name, point in sensors:
        xyz = ", ".join(str(float(c)) for c in point)
        text += f'[[sensors]]\nname = "{name}"\npoint = [{xyz}]\n'
    return text
