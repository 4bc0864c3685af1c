-- Admission by behaviour (docs/service.md#admission): an uploaded skill is answered only once a
-- worker has shown in the simulator that it passes the library's bar on its own class, or once
-- an operator forces it. Skills stored before this keep being answered.
ALTER TABLE skills ADD COLUMN admission TEXT NOT NULL DEFAULT 'admitted'
    CHECK (admission IN ('pending', 'admitted', 'forced'));
-- The qualification's figures (JSON) once a worker has reported them.
ALTER TABLE skills ADD COLUMN qualification TEXT;
-- Who forced a skill past its qualification, and when (`token <id> at <time>`).
ALTER TABLE skills ADD COLUMN forced_by TEXT;

-- What a job does: fine-tune a base skill for a target, or qualify an uploaded skill.
ALTER TABLE jobs ADD COLUMN kind TEXT NOT NULL DEFAULT 'refine'
    CHECK (kind IN ('refine', 'qualify'));

-- The outcome atlas (docs/answers.md): the grids it measures over, and each skill's or blend's
-- measured cells, kept with the skill named first among its members.
CREATE TABLE atlas_grids (
    id   INTEGER PRIMARY KEY CHECK (id = 1),
    body TEXT NOT NULL
);
CREATE TABLE atlas_entries (
    id      INTEGER PRIMARY KEY,
    skill   TEXT NOT NULL REFERENCES skills (name),
    -- The members and arena, e.g. `floc_3_fixed+floc_4_fixed|1,6`: one entry each.
    key     TEXT NOT NULL UNIQUE,
    body    TEXT NOT NULL
);
