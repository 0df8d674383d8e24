# Turns a file into a C++ source defining `const std::string_view <symbol>`.
# Usage: cmake -DINPUT=... -DOUTPUT=... -DSYMBOL=... -P EmbedFile.cmake
file(READ "${INPUT}" hex HEX)
string(LENGTH "${hex}" length)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "'\\\\x\\1'," bytes "${hex}")
math(EXPR size "${length} / 2")
file(WRITE "${OUTPUT}" "// Generated from ${INPUT}; do not edit.\n#include <string_view>\nnamespace nimbus::embedded {\nstatic const char kData[] = {${bytes} 0};\nextern const std::string_view ${SYMBOL}(kData, ${size});\n}\n")
