<!-- Controller types for the controller manager unit tests (module cm_test_controllers,
     importable because conftest.py puts test/unit on sys.path). -->
<class_libraries>
  <library path="cm_test_controllers">
    <class name="cm_test/PositionController" type="cm_test_controllers.PositionController"
           base_class_type="controller_interface::ControllerBase">
      <description>Holds its start position (position interface).</description>
    </class>
    <class name="cm_test/VelocityController" type="cm_test_controllers.VelocityController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/EffortController" type="cm_test_controllers.EffortController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/PositionEffortController" type="cm_test_controllers.PositionEffortController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/PositionVelocityController" type="cm_test_controllers.PositionVelocityController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/StateController" type="cm_test_controllers.StateController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/MultiInterfaceController" type="cm_test_controllers.MultiInterfaceController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/OptionalModelController" type="cm_test_controllers.OptionalModelController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/MissingInterfaceController" type="cm_test_controllers.MissingInterfaceController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/MissingResourceController" type="cm_test_controllers.MissingResourceController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/InitFaultController" type="cm_test_controllers.InitFaultController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/InitRefuseController" type="cm_test_controllers.InitRefuseController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/StartFaultController" type="cm_test_controllers.StartFaultController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/StopFaultController" type="cm_test_controllers.StopFaultController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/UpdateFaultController" type="cm_test_controllers.UpdateFaultController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/ConstructorFaultController" type="cm_test_controllers.ConstructorFaultController"
           base_class_type="controller_interface::ControllerBase"/>
  </library>
  <library path="cm_test_controllers">
    <!-- Types that resolve badly: each must give one clear error when loaded. -->
    <class name="cm_test/NotAController" type="cm_test_controllers.NotAController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/NotAClass" type="cm_test_controllers.not_a_class"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/MissingClass" type="cm_test_controllers.NoSuchController"
           base_class_type="controller_interface::ControllerBase"/>
    <class name="cm_test/BadImport" type="cm_test_no_such_module.Controller"
           base_class_type="controller_interface::ControllerBase"/>
  </library>
</class_libraries>
