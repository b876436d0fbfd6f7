# cmake -DSRC=web_static -DNODE_MODULES=.../node_modules -DOUT=<build>/web -P stage.cmake
# Copies the dashboard and the parts of three.js it imports. Browsers resolve only relative
# module specifiers without an import map, and the daemon's Content-Security-Policy allows no
# inline script (an import map is one), so the add-ons' `from 'three'` is rewritten to the
# file next to them.
file(REMOVE_RECURSE ${OUT})
file(MAKE_DIRECTORY ${OUT}/js ${OUT}/vendor/three)
file(GLOB top ${SRC}/*.html ${SRC}/*.css ${SRC}/*.svg)
file(COPY ${top} DESTINATION ${OUT})
file(GLOB js ${SRC}/js/*.js)
file(COPY ${js} DESTINATION ${OUT}/js)

set(three ${NODE_MODULES}/three)
file(COPY ${three}/build/three.module.js ${three}/build/three.core.js ${three}/LICENSE
     DESTINATION ${OUT}/vendor/three)
foreach(addon controls/OrbitControls.js)
  file(READ ${three}/examples/jsm/${addon} text)
  string(REPLACE "from 'three';" "from './three.module.js';" text "${text}")
  get_filename_component(name ${addon} NAME)
  file(WRITE ${OUT}/vendor/three/${name} "${text}")
endforeach()
