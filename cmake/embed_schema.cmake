# Turns configs/schema.json into a C++ source so the loader enforces the shipped schema.
file(READ ${IN} SCHEMA)
file(WRITE ${OUT} "namespace piezo::config {\nextern const char* const kScenarioSchemaText;\nconst char* const kScenarioSchemaText = R\"piezoschema(${SCHEMA})piezoschema\";\n}\n")
