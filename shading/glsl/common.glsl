// Transforms shared by every program: model-view and normal matrix composed on the CPU in float64.
uniform mat4 u_modelview;
uniform mat4 u_projection;
uniform mat3 u_normal_matrix;  // inverse-transpose of the model-view's upper 3x3
