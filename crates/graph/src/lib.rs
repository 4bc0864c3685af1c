//! The skill graph of the paper (SPEC §2–§4): feature schema, sample library, TransH model,
//! training and the select / blend / refine query. Knows nothing of HTTP or SQL.
