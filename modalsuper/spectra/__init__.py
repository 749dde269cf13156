"""Spectra of sensor signals and their identification with the modes.

After the pulse every elastic mode is a sinusoid, so the elastic part of a
sensor signal has a *line spectrum* that the modal solution gives exactly;
the FFT of a finite record sees each line through the window. The package,
in the order of use:

- `modalsuper.spectra.signal`: `amplitude_spectrum` (one-sided, in the units
  of x), `window_info` (coherent gain, scalloping loss, resolution, side-lobe
  level) and `elastic_signals` (the sensor signals with the rigid-body part
  H0 removed exactly through the modal coordinates, not by filtering; this is
  what lets a free, tumbling body be analysed: the paper, Part II, Sect. 2,
  could not, and inserted a rigid block instead).
- `modalsuper.spectra.peaks`: `find_peaks_spectrum`, `match_peaks`,
  `precision_recall`: peaks, their modes, and how well the detected peaks
  agree with the predicted lines.
- `modalsuper.spectra.lines`: `line_spectrum` (the exact lines after the
  pulse) and `check_aliasing` (an `AliasWarning` when modes above the
  Nyquist frequency carry energy, with the folded frequencies where they
  show).
- `modalsuper.spectra.rotating`: `rotating_line_spectrum` (the lines of a
  sensor on a tumbling body: rotation lines, modes and their sidebands) and
  `rotation_fourier` (the Fourier series of a torque-free rotation).
- `modalsuper.spectra.identification`: `identify`, all of it per sensor, each
  peak labelled (`PeakLabel`: mode, rotation, sideband or unexplained).

Every name is re-exported here: ``from modalsuper.spectra import identify``.

Resolution
----------
Two lines closer than the window's -6 dB main-lobe width (``k / T``
Hz, T the record length, ``k = WindowInfo.resolution_bins``: 1.21 for the
rectangular window, 2.00 for Hann) merge into one peak (Harris 1978). Zero
padding interpolates the spectrum (smaller scalloping error, finer peak
positions) but does not improve this: separating two modes ``df`` Hz apart
needs a record ``T >= k / df``.
"""

from .identification import PEAK_KINDS, Identification, PeakLabel, SensorIdentification, identify
from .lines import (DEFAULT_ALIAS_RTOL, AliasedMode, AliasWarning, LineSpectrum, alias_frequency,
                    check_aliasing, line_spectrum)
from .peaks import (DEFAULT_PROMINENCE, PeakMatch, Peaks, PrecisionRecall, cluster_note,
                    find_peaks_spectrum, match_peaks, mode_clusters, precision_recall)
from .rotating import (RotatingLineSpectrum, RotationFourier, rotating_line_spectrum,
                       rotation_fourier)
from .signal import WindowInfo, amplitude_spectrum, elastic_signals, window_info

__all__ = [
    "AliasWarning", "WindowInfo", "window_info", "amplitude_spectrum", "alias_frequency",
    "elastic_signals", "Peaks", "find_peaks_spectrum", "PeakMatch", "match_peaks",
    "LineSpectrum", "line_spectrum", "PrecisionRecall", "precision_recall", "AliasedMode",
    "check_aliasing", "identify", "Identification", "SensorIdentification", "DEFAULT_PROMINENCE", "DEFAULT_ALIAS_RTOL",
    "mode_clusters", "cluster_note",
    "PeakLabel", "PEAK_KINDS", "RotatingLineSpectrum", "RotationFourier",
    "rotating_line_spectrum", "rotation_fourier",
]
