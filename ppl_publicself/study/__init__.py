"""The paper's human study (section 5): the browser experiment, its lab server and its database.

Participants watch episodes from the observer's view frame by frame and, at every frame, move a
0 to 100 slider: "How likely is it that the robot wants an apple?" (figure 6). This subpackage
makes and runs that experiment; ``publicself compare`` lines the answers up with the models.

* :func:`build_site` (``publicself experiment build``): the stimuli and the page, a static folder
  (:mod:`~ppl_publicself.study.stimuli`, which documents how frames align with posterior rows);
* :class:`LabServer` (``publicself experiment serve``): serves the folder on 127.0.0.1 and stores
  every trial in SQLite as it arrives (:mod:`~ppl_publicself.study.server`);
* :class:`TrialStore`, :func:`export_csv` (``publicself experiment export``): the database and its
  tidy CSV ``participant, episode, step, p_apple, rt_ms, order, ...``
  (:mod:`~ppl_publicself.study.store`).

::

    from ppl_publicself import study
    study.build_site("site")
    with study.LabServer("site", "study.sqlite", port=0).start() as lab:
        print(lab.url)      # participants open this
        ...
    study.export_csv("study.sqlite", "judgments.csv")
"""

from .server import LabServer
from .stimuli import ALIGNMENT, QUESTION, build_site, episode_order, load_manifest, practice_episode
from .store import CSV_COLUMNS, TrialError, TrialStore, export_csv, validate_trials

__all__ = ["build_site", "load_manifest", "practice_episode", "episode_order", "LabServer", "TrialStore",
           "TrialError", "validate_trials", "export_csv", "CSV_COLUMNS", "ALIGNMENT", "QUESTION"]
