# Embeds the GLSL templates of this folder into a C++ header of raw string literals, so the
# shaders are real .glsl files in the source tree and need no files at run time.
#   cmake -DOUT=<header> -DFILES="<a.glsl>|<b.glsl>|..." -P embed.cmake
# The header defines mvr::gl::embedded::kShaderFiles[] = {{"name.glsl", "text"}, ...}.
if(NOT OUT OR NOT FILES)
  message(FATAL_ERROR "embed.cmake needs -DOUT=... and -DFILES=...")
endif()
string(REPLACE "|" ";" FILES "${FILES}")
set(delim "MVRGLSL")
set(body "")
foreach(f ${FILES})
  file(READ "${f}" text)
  string(FIND "${text}" ")${delim}\"" clash)
  if(NOT clash EQUAL -1)
    message(FATAL_ERROR "${f} contains the raw-string delimiter )${delim}\"")
  endif()
  get_filename_component(name "${f}" NAME)
  string(APPEND body "    {\"${name}\", R\"${delim}(${text})${delim}\"},\n")
endforeach()
set(content "// Generated from plugin/vtk/shaders/*.glsl by embed.cmake. Do not edit.
#pragma once

namespace mvr::gl::embedded {

struct ShaderFile {
    const char* name;
    const char* text;
};

inline constexpr ShaderFile kShaderFiles[] = {
${body}};

}  // namespace mvr::gl::embedded
")
# Rewrite only when the text changed, so an unrelated build step does not recompile users.
if(EXISTS "${OUT}")
  file(READ "${OUT}" old)
  if(old STREQUAL content)
    return()
  endif()
endif()
file(WRITE "${OUT}" "${content}")
