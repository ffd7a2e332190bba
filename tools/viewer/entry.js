// The parts of three.js the report's viewer uses (the cloud, the surface mesh and its lights), bundled
// into one classic script that defines the global `DMVSNetThree` (a self-contained HTML page cannot
// import ES modules from files).
export {
  AmbientLight, BufferAttribute, BufferGeometry, Color, DirectionalLight, DoubleSide, Float32BufferAttribute,
  LineBasicMaterial, LineSegments, Matrix4, Mesh, MeshLambertMaterial, PerspectiveCamera, Points,
  PointsMaterial, Scene, Vector3, WebGLRenderer,
} from "three";
export { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
