/* Export macro of vtkBTIsosurface for a plain CMake build (vtk/CMakeLists.txt).
 * A VTK module build (e.g. a ParaView plugin) generates its own vtkBTIsosurfaceModule.h
 * with the same macro and does not put this folder on the include path. */
#ifndef vtkBTIsosurfaceModule_h
#define vtkBTIsosurfaceModule_h

#if defined(_WIN32) && defined(vtkBTIsosurface_EXPORTS)
#define VTKBTISOSURFACE_EXPORT __declspec(dllexport)
#elif defined(_WIN32) && !defined(VTKBTISOSURFACE_STATIC)
#define VTKBTISOSURFACE_EXPORT __declspec(dllimport)
#else
#define VTKBTISOSURFACE_EXPORT __attribute__((visibility("default")))
#endif

#endif
