#pragma once
// The SQL schema of a geneatlas database, version kSchemaVersion (docs/store.md).
namespace geneatlas::store {

inline constexpr const char* kSchemaSql = R"sql(
CREATE TABLE meta(
  key   TEXT PRIMARY KEY,
  value TEXT NOT NULL
);
CREATE TABLE sections(
  number            INTEGER PRIMARY KEY,
  name              TEXT NOT NULL,
  atlas_json        TEXT NOT NULL,   -- the atlas file (docs/formats.md) this section uses
  atlas_sha256      TEXT NOT NULL,
  num_level0_quads  INTEGER NOT NULL CHECK (num_level0_quads > 0),
  fine_level        INTEGER NOT NULL CHECK (fine_level BETWEEN 0 AND 8),
  changes           INTEGER NOT NULL DEFAULT 0   -- Database::section_changes (version 2)
);
CREATE TABLE regions(
  section      INTEGER NOT NULL REFERENCES sections(number),
  region_id    INTEGER NOT NULL,
  name         TEXT NOT NULL,
  acronym      TEXT NOT NULL,
  color        TEXT NOT NULL,
  ontology_id  INTEGER,
  covers_json  TEXT NOT NULL,        -- [{"id", "acronym", "name"}]
  num_quads    INTEGER NOT NULL,     -- level-0 quads of the region
  PRIMARY KEY (section, region_id)
);
CREATE TABLE genes(
  id    INTEGER PRIMARY KEY,
  name  TEXT NOT NULL UNIQUE COLLATE NOCASE
);
CREATE TABLE gene_aliases(
  gene_id  INTEGER NOT NULL REFERENCES genes(id),
  alias    TEXT NOT NULL COLLATE NOCASE,
  PRIMARY KEY (alias, gene_id)
);
CREATE TABLE images(
  id           INTEGER PRIMARY KEY,
  path         TEXT NOT NULL,
  sha256       TEXT NOT NULL UNIQUE,
  gene_id      INTEGER NOT NULL REFERENCES genes(id),
  section      INTEGER REFERENCES sections(number),
  status       TEXT NOT NULL CHECK (status IN ('ok', 'flagged', 'failed')),
  flags_json   TEXT NOT NULL DEFAULT '[]',
  fit_json     TEXT,
  fit_error    REAL,
  error        TEXT NOT NULL DEFAULT '',
  timings_json TEXT NOT NULL DEFAULT '{}',
  width        INTEGER NOT NULL DEFAULT 0,
  height       INTEGER NOT NULL DEFAULT 0,
  pixel_size_um REAL NOT NULL CHECK (pixel_size_um > 0),   -- version 3
  preferred    INTEGER NOT NULL DEFAULT 0,
  ingested_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
  CHECK (status = 'failed' OR section IS NOT NULL)
);
CREATE INDEX images_by_gene_section ON images(gene_id, section);
CREATE INDEX images_by_section ON images(section, status);
-- One row per image and level 0..fine_level: the counts, encoded (encoding.h).
CREATE TABLE counts(
  id        INTEGER PRIMARY KEY,
  image_id  INTEGER NOT NULL REFERENCES images(id),
  level     INTEGER NOT NULL,
  total_cells INTEGER NOT NULL,
  data      BLOB NOT NULL,
  UNIQUE (image_id, level)
);
CREATE TABLE summaries(
  image_id  INTEGER NOT NULL REFERENCES images(id),
  kind      TEXT NOT NULL,
  data      BLOB NOT NULL,
  PRIMARY KEY (image_id, kind)
);
)sql";

}  // namespace geneatlas::store
