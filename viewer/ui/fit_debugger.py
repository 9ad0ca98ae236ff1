"""TEMPORARY (issue 17): the fit debugger moved to ``viewer/ui/screens/fit_debugger.py``.

Only ``motionscope/cli/debug_fit.py`` (issue 14's branch owns it while it is open) still
imports these names from here. Once that branch is merged, change its import to
``from motionscope.viewer.ui.screens.fit_debugger import FitDebugger, panel`` and delete
this file.
"""

from motionscope.viewer.ui.screens.fit_debugger import FitDebugger, FitRun
from motionscope.viewer.ui.screens.fit_debugger import panel as fit_debugger_panel

__all__ = ["FitDebugger", "FitRun", "fit_debugger_panel"]
