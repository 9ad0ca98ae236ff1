"""The rating store's SQLite schema, as migrations: ``MIGRATIONS[v]`` takes a store from
version ``v`` to ``v + 1`` (``PRAGMA user_version``). Append a migration to change the schema;
never edit one that has shipped.
"""

_V1 = """
CREATE TABLE studies (
  id INTEGER PRIMARY KEY, name TEXT NOT NULL UNIQUE, description TEXT NOT NULL DEFAULT '',
  rubric_json TEXT NOT NULL, rubric_id TEXT NOT NULL, seed INTEGER NOT NULL,
  raters_per_item INTEGER, created_at TEXT NOT NULL);
CREATE TABLE motions (
  id INTEGER PRIMARY KEY, content_hash TEXT NOT NULL UNIQUE, fps REAL NOT NULL,
  num_frames INTEGER NOT NULL, data BLOB NOT NULL, meta_json TEXT NOT NULL DEFAULT '{}');
CREATE TABLE items (
  id INTEGER PRIMARY KEY, study_id INTEGER NOT NULL REFERENCES studies(id), key TEXT NOT NULL,
  prompt TEXT NOT NULL, category TEXT NOT NULL, family TEXT NOT NULL DEFAULT '',
  actions_json TEXT NOT NULL, UNIQUE (study_id, key));
CREATE TABLE sequences (
  id INTEGER PRIMARY KEY, item_id INTEGER NOT NULL REFERENCES items(id), method TEXT NOT NULL,
  motion_id INTEGER NOT NULL REFERENCES motions(id), UNIQUE (item_id, method));
CREATE TABLE raters (
  id INTEGER PRIMARY KEY, study_id INTEGER NOT NULL REFERENCES studies(id), name TEXT NOT NULL,
  created_at TEXT NOT NULL, UNIQUE (study_id, name));
CREATE TABLE assignments (
  id INTEGER PRIMARY KEY, rater_id INTEGER NOT NULL REFERENCES raters(id),
  position INTEGER NOT NULL, item_id INTEGER NOT NULL REFERENCES items(id),
  left_sequence_id INTEGER NOT NULL REFERENCES sequences(id),
  right_sequence_id INTEGER REFERENCES sequences(id), UNIQUE (rater_id, position));
CREATE TABLE submissions (
  id INTEGER PRIMARY KEY, assignment_id INTEGER NOT NULL REFERENCES assignments(id),
  revision INTEGER NOT NULL, preference TEXT CHECK (preference IN ('left', 'right', 'tie')),
  comment TEXT NOT NULL DEFAULT '', time_spent_s REAL NOT NULL, started_at TEXT,
  submitted_at TEXT NOT NULL, app_version TEXT NOT NULL, UNIQUE (assignment_id, revision));
CREATE TABLE ratings (
  id INTEGER PRIMARY KEY, submission_id INTEGER NOT NULL REFERENCES submissions(id),
  sequence_id INTEGER NOT NULL REFERENCES sequences(id),
  side TEXT NOT NULL CHECK (side IN ('left', 'right')),
  score INTEGER NOT NULL CHECK (score BETWEEN 1 AND 10), labels_json TEXT NOT NULL,
  UNIQUE (submission_id, side));
CREATE TABLE judge_assessments (
  id INTEGER PRIMARY KEY, sequence_id INTEGER NOT NULL REFERENCES sequences(id),
  judge TEXT NOT NULL, judge_version TEXT NOT NULL, rubric_id TEXT NOT NULL,
  labels_json TEXT NOT NULL, not_judged_json TEXT NOT NULL, score REAL NOT NULL,
  rationale TEXT NOT NULL DEFAULT '', details_json TEXT NOT NULL DEFAULT '{}',
  created_at TEXT NOT NULL);
"""

# v2: which client submitted (the desktop app or the web page share one store), and indexes
# for the per-rater and per-judge lookups the screens make on every item.
_V2 = """
ALTER TABLE submissions ADD COLUMN client TEXT NOT NULL DEFAULT 'desktop';
CREATE INDEX submissions_by_assignment ON submissions (assignment_id, revision);
CREATE INDEX assignments_by_rater ON assignments (rater_id, position);
CREATE INDEX assessments_by_judge ON judge_assessments (judge, sequence_id);
"""

# v3: per-rater invitation links for the web page (``motionscope study invite``). Only a
# SHA-256 of each token is kept, so a copy of the store cannot sign anyone in; revoking sets
# revoked_at (the row stays, for the record).
_V3 = """
CREATE TABLE invites (
  id INTEGER PRIMARY KEY, rater_id INTEGER NOT NULL REFERENCES raters(id),
  token_sha256 TEXT NOT NULL UNIQUE, created_at TEXT NOT NULL, revoked_at TEXT);
CREATE INDEX invites_by_rater ON invites (rater_id);
"""

# v4: the key a client gives a submission (the web page's outbox entry), so a retry whose
# first answer was lost returns the stored revision instead of storing a duplicate one.
_V4 = """
ALTER TABLE submissions ADD COLUMN client_key TEXT;
CREATE UNIQUE INDEX submissions_by_client_key ON submissions (assignment_id, client_key) WHERE client_key IS NOT NULL;
"""

# v5: study design (engine/rating/study.py). ``studies.design_json``: core_items, repeats and
# repeat_gap, so a rater enrolled later is planned the same way; ``items.core``: the item is in
# the planned overlap; ``sequences.gold_json``: the rubric labels known for a gold motion (NULL:
# not gold); ``assignments.repeat_of``: the assignment a repeat trial shows again, sides swapped.
# What the rating screens read (``Store.assignment``, the web page's payloads) carries none of it.
_V5 = """
ALTER TABLE studies ADD COLUMN design_json TEXT NOT NULL DEFAULT '{}';
ALTER TABLE items ADD COLUMN core INTEGER NOT NULL DEFAULT 0;
ALTER TABLE sequences ADD COLUMN gold_json TEXT;
ALTER TABLE assignments ADD COLUMN repeat_of INTEGER REFERENCES assignments(id);
"""

MIGRATIONS: tuple[str, ...] = (_V1, _V2, _V3, _V4, _V5)
SCHEMA_VERSION = len(MIGRATIONS)
